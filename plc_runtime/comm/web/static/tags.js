"use strict";
HMI.pageSetup = function () {
  const body = document.querySelector("#tagtable tbody");
  for (const t of HMI.meta.tags) {
    const tr = document.createElement("tr");
    tr.dataset.row = t.name;
    tr.dataset.text = (t.name + " " + t.description).toLowerCase();
    const cells = [t.name, null, t.type + (t.unit ? " [" + t.unit + "]" : "") +
      (t.lo !== null && t.hi !== null ? " " + t.lo + ".." + t.hi : ""), t.access, null, t.description];
    cells.forEach(function (c, i) {
      const td = document.createElement("td");
      if (i === 1) { td.className = "value"; td.dataset.tag = t.name; td.textContent = "?"; }
      else if (i === 4) { if (t.access === "readwrite") { td.dataset.write = t.name; } }
      else td.textContent = c;
      tr.append(td);
    });
    body.append(tr);
  }
  const filter = document.getElementById("filter");
  const count = document.getElementById("count");
  const apply = function () {
    const q = filter.value.trim().toLowerCase();
    let n = 0;
    for (const tr of body.children) {
      const show = q === "" || tr.dataset.text.includes(q);
      tr.style.display = show ? "" : "none";
      if (show) n++;
    }
    count.textContent = n + " tag(s)";
  };
  filter.oninput = apply;
  apply();
};
