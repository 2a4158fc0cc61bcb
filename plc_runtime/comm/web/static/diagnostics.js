"use strict";
HMI.pageSetup = function () {
  const box = document.getElementById("tasks");
  const fields = ["state", "scan_time_ms", "scan_time_max_ms", "lateness_p50_ms",
    "lateness_p99_ms", "lateness_max_ms", "overruns", "skipped", "fault", "watchdog"];
  const tasks = new Set(HMI.meta.tags.filter(function (t) { return t.name.startsWith("task."); })
    .map(function (t) { return t.name.split(".")[1]; }));
  for (const task of tasks) {
    const h = document.createElement("h4"); h.textContent = task;
    const table = document.createElement("table");
    for (const f of fields) {
      const name = "task." + task + "." + f;
      if (!HMI.specs[name]) continue;
      const tr = document.createElement("tr");
      const a = document.createElement("td"); a.textContent = f;
      const v = document.createElement("td"); v.dataset.tag = name; v.textContent = "?";
      tr.append(a, v); table.append(tr);
    }
    box.append(h, table);
  }
  HMI.onValues(function () {
    document.getElementById("msgs").textContent = String(HMI.messages);
    if (HMI.messages % 10 !== 0) return;
    const s = HMI.lag.slice().sort(function (a, b) { return a - b; });
    document.getElementById("lag50").textContent = (1000 * s[Math.floor(s.length / 2)]).toFixed(1) + " ms";
    document.getElementById("lagmax").textContent = (1000 * s[s.length - 1]).toFixed(1) + " ms";
  });
};
