"use strict";
// A PID faceplate (TIA's PID_Compact commissioning view): one per function-block instance.
const STATES = ["inactive", "pretuning", "fine tuning", "automatic", "manual", "substitute output"];
const MODES = [[0, "Inactive"], [1, "Start pretuning"], [2, "Start fine tuning"], [3, "Automatic"],
  [4, "Manual"]];
const STATUS_PINS = ["State", "SUT_State", "TIR_State", "ProgressStatus", "Setpoint", "Input",
  "Output", "ErrorBits", "Warning", "Error", "e_q", "ec_q", "dKp", "dKi", "dKd"];
const PARAM_PINS = ["Gain", "Ti", "Td", "Kp0", "Ki0", "Kd0", "Kp", "Ki", "Kd", "FuzzyEnable"];
const MODE_PINS = ["ManualEnable", "ManualValue", "Mode"];

function row(table, label, tag, writable) {
  const tr = document.createElement("tr");
  const a = document.createElement("td"); a.textContent = label;
  const v = document.createElement("td"); v.className = "value"; v.dataset.tag = tag;
  v.textContent = "?";
  const w = document.createElement("td");
  if (writable) w.dataset.write = tag;
  tr.append(a, v, w); table.append(tr);
}

HMI.pageSetup = function () {
  const select = document.getElementById("instance");
  const params = new URLSearchParams(location.search);
  for (const i of HMI.meta.instances) {
    const o = document.createElement("option"); o.value = i.name; o.textContent = i.name + " (" + i.type + ")";
    select.append(o);
  }
  const inst = HMI.meta.instances.find(function (i) { return i.name === params.get("instance"); })
    || HMI.meta.instances[0];
  if (!inst) return;
  select.value = inst.name;
  select.onchange = function () { location.search = "?instance=" + encodeURIComponent(select.value); };
  document.getElementById("inst-desc").textContent = inst.description;
  const pins = inst.pins;
  const writable = function (tag) { return HMI.specs[tag] && HMI.specs[tag].access === "readwrite"; };
  for (const [table, list] of [["status-table", STATUS_PINS], ["param-table", PARAM_PINS],
    ["mode-table", MODE_PINS]]) {
    for (const pin of list) {
      if (pins[pin]) row(document.getElementById(table), pin, pins[pin], writable(pins[pin]));
    }
  }
  if (pins.State) {
    const tr = document.createElement("tr");
    const a = document.createElement("td"); a.textContent = "State (name)";
    const v = document.createElement("td"); v.id = "state-name";
    tr.append(a, v); document.getElementById("status-table").prepend(tr);
    HMI.onValues(function () {
      v.textContent = STATES[HMI.values[pins.State]] || String(HMI.values[pins.State]);
    });
  }
  const buttons = document.getElementById("mode-buttons");
  const reason = document.getElementById("mode-reason");
  if (pins.Mode && pins.ModeActivate) {
    for (const [mode, label] of MODES) {
      const b = document.createElement("button");
      b.className = "wbutton"; b.textContent = label; b.dataset.mode = String(mode);
      b.onclick = async function () {
        reason.textContent = "...";
        const r = await HMI.api("/api/mode", { method: "POST", body: { instance: inst.name, mode: mode } });
        const body = r.body || {};
        reason.textContent = r.status === 200 ? label + ": taken"
          : label + ": not taken (" + (body.outcome || r.status) + ") " + (body.error || "");
      };
      buttons.append(b, " ");
    }
  } else {
    buttons.textContent = "This block takes no mode commands; use ManualEnable below.";
  }
  if (pins.ErrorAck) {
    const b = document.createElement("button");
    b.className = "wbutton"; b.id = "error-ack"; b.textContent = "Acknowledge errors";
    b.onclick = async function () {
      const r = await HMI.write({ [pins.ErrorAck]: true });
      reason.textContent = r.ok ? "errors acknowledged" : Object.values(r.errors)[0];
    };
    buttons.append(b);
  }
  // its trend: setpoint, input and output, the last 10 min at 5 Hz
  const tags = ["Setpoint", "Input", "Output"].map(function (p) { return pins[p]; }).filter(Boolean);
  Plotly.newPlot("trend-pid", tags.map(function (t, i) {
    return { x: [], y: [], name: t, mode: "lines", yaxis: i === 2 ? "y2" : "y" };
  }), { margin: { t: 20, r: 60, l: 50, b: 40 }, xaxis: { type: "date" },
    yaxis2: { overlaying: "y", side: "right" }, legend: { orientation: "h" } },
  { displaylogo: false, responsive: true });
  let last = 0; const pend = { t: [], v: tags.map(function () { return []; }) };
  HMI.onValues(function (msg) {
    if (msg.wall - last < 0.2) return;
    last = msg.wall;
    pend.t.push(new Date(msg.wall * 1000));
    tags.forEach(function (t, i) { pend.v[i].push(HMI.values[t]); });
  });
  setInterval(function () {
    if (pend.t.length === 0) return;
    Plotly.extendTraces("trend-pid", { x: tags.map(function () { return pend.t.slice(); }), y: pend.v },
      tags.map(function (_t, i) { return i; }), 3000);
    pend.t = []; pend.v = tags.map(function () { return []; });
  }, 500);
};
