"use strict";
// Alarm tags: BOOL tags under alarm.*, and the runtime's own plc.fault / retain_error /
// task.*.fault / task.*.watchdog.
HMI.pageSetup = function () {
  const body = document.querySelector("#alarm-table tbody");
  const isAlarm = function (t) {
    return t.type === "BOOL" && (t.name.startsWith("alarm.") ||
      /^(plc\.(fault|retain_error)|task\.[^.]+\.(fault|watchdog))$/.test(t.name));
  };
  for (const t of HMI.meta.tags.filter(isAlarm)) {
    const tr = document.createElement("tr");
    const a = document.createElement("td"); a.textContent = t.name;
    const s = document.createElement("td"); s.dataset.tag = t.name; s.dataset.alarm = t.name;
    s.dataset.unit = "no"; s.textContent = "?";
    const d = document.createElement("td"); d.textContent = t.description;
    tr.append(a, s, d);
    body.append(tr);
  }
  const STATE = { active_unack: "active, unacknowledged", active_ack: "active, acknowledged",
    cleared_unack: "cleared, unacknowledged" };
  const when = function (t) { return t === null ? "" : new Date(t * 1000).toLocaleTimeString(); };
  const cells = function (tr, texts) {
    for (const x of texts) { const td = document.createElement("td"); td.textContent = x; tr.append(td); }
  };
  const refresh = async function () {
    const r = await HMI.api("/api/alarms");
    if (r.status !== 200) return;
    const list = document.querySelector("#alarm-list tbody");
    list.textContent = "";
    for (const a of r.body.alarms) {
      const tr = document.createElement("tr");
      tr.dataset.alarmRow = a.name; tr.dataset.state = a.state;
      tr.className = a.state === "active_unack" ? "alarm" : "";
      cells(tr, [a.name, STATE[a.state], when(a.came), when(a.went),
        a.acked === null ? "" : when(a.acked) + " " + a.acked_by, a.description]);
      list.append(tr);
    }
    const hist = document.querySelector("#alarm-history tbody");
    hist.textContent = "";
    for (const e of r.body.history) {
      const tr = document.createElement("tr");
      cells(tr, [when(e.t), e.name, e.event, e.user]);
      hist.append(tr);
    }
  };
  refresh();
  setInterval(refresh, 1000);
  const ack = document.getElementById("ack");
  ack.onclick = async function () {
    const r = await HMI.api("/api/alarms/ack", { method: "POST" });
    document.getElementById("ack-reason").textContent = r.status === 200
      ? "acknowledged: " + (r.body.acknowledged.join(", ") || "none")
      : ((r.body && r.body.error) || ("HTTP " + r.status));
    refresh();
  };
};
