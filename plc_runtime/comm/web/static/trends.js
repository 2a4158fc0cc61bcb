"use strict";
// Both loops live, 5 samples a second, the last 10 min kept in the page (plotly.js).
const LOOPS = [
  { div: "trend-pressure", title: "Pressure loop (PID_Compact)",
    tags: ["spray.pressure_sp", "spray.pressure_pv", "spray.pump_speed"],
    names: ["SP [bar]", "PV [bar]", "output [%]"] },
  { div: "trend-flow", title: "Flow loop (fuzzy PID)",
    tags: ["spray.flow_target", "spray.flow_pv", "pid.flow.Output"],
    names: ["SP [L/min]", "PV [L/min]", "output [L/min]"] },
];
const KEEP = 3000;  // 10 min at 5 Hz
const SAMPLE_S = 0.2;
HMI.trend = { t: [], v: {} };
HMI.pageSetup = function () {
  for (const loop of LOOPS) {
    const traces = loop.tags.map(function (tag, i) {
      HMI.trend.v[tag] = [];
      return { x: [], y: [], name: loop.names[i], mode: "lines", yaxis: i === 2 ? "y2" : "y" };
    });
    Plotly.newPlot(loop.div, traces, {
      title: { text: loop.title }, margin: { t: 40, r: 60, l: 50, b: 40 },
      xaxis: { type: "date" }, yaxis: { title: { text: "SP, PV" } },
      yaxis2: { title: { text: "output" }, overlaying: "y", side: "right" },
      dragmode: "zoom", legend: { orientation: "h" },
    }, { displaylogo: false, responsive: true });
  }
  // samples at 5 Hz; the charts redraw twice a second (a redraw costs the browser far more
  // than a sample, and a busy machine should not fall behind)
  let last = 0;
  const pending = { t: [], v: {} };
  HMI.onValues(function (msg) {
    if (msg.wall - last < SAMPLE_S) return;
    last = msg.wall;
    const when = new Date(msg.wall * 1000);
    HMI.trend.t.push(when);
    pending.t.push(when);
    if (HMI.trend.t.length > KEEP) HMI.trend.t.shift();
    for (const tag of Object.keys(HMI.trend.v)) {
      const arr = HMI.trend.v[tag];
      arr.push(HMI.values[tag]);
      if (arr.length > KEEP) arr.shift();
      (pending.v[tag] = pending.v[tag] || []).push(HMI.values[tag]);
    }
  });
  setInterval(function () {
    if (pending.t.length === 0) return;
    for (const loop of LOOPS) {
      Plotly.extendTraces(loop.div, {
        x: loop.tags.map(function () { return pending.t.slice(); }),
        y: loop.tags.map(function (tag) { return pending.v[tag]; }),
      }, loop.tags.map(function (_t, i) { return i; }), KEEP);
    }
    pending.t = []; pending.v = {};
  }, 500);
  // CSV of what is shown: the samples inside the x range of the first chart
  HMI.trendCsv = function () {
    const div = document.getElementById(LOOPS[0].div);
    const range = div.layout.xaxis.autorange ? null : div.layout.xaxis.range;
    const lo = range ? new Date(range[0]).getTime() : -Infinity;
    const hi = range ? new Date(range[1]).getTime() : Infinity;
    const tags = LOOPS.flatMap(function (l) { return l.tags; });
    const lines = ["time," + tags.join(",")];
    HMI.trend.t.forEach(function (t, i) {
      const ms = t.getTime();
      if (ms < lo || ms > hi) return;
      lines.push(t.toISOString() + "," + tags.map(function (g) { return HMI.trend.v[g][i]; }).join(","));
    });
    return lines.join("\n") + "\n";
  };
  document.getElementById("csv").onclick = function () {
    const blob = new Blob([HMI.trendCsv()], { type: "text/csv" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob); a.download = "trend.csv"; a.click();
  };
};
