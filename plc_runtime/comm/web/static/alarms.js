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
  const ack = document.getElementById("ack");
  ack.onclick = async function () {
    const r = await HMI.write({ "spray.alarm_ack": true });
    document.getElementById("ack-reason").textContent =
      r.ok ? "acknowledged" : Object.values(r.errors)[0];
  };
};
