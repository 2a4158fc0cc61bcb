"use strict";
// clogged nozzles: the simulation clogs nozzle sim.clog_nozzle (0: all) by sim.clog_pct
HMI.pageSetup = function () {
  HMI.onValues(function (msg) {
    if (!("sim.clog_nozzle" in msg.values) && !("sim.clog_pct" in msg.values)) return;
    const which = HMI.values["sim.clog_nozzle"], pct = HMI.values["sim.clog_pct"] || 0;
    for (let k = 1; k <= 12; k++) {
      const el = document.getElementById("nozzle-" + k);
      if (el) el.classList.toggle("clogged", pct > 0 && (which === 0 || which === k));
    }
  });
};
