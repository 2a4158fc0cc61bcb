// The pages' shared part: the JSON API, the login bar, the live stream, data-tag updates.
// Every live value is an element with data-tag="<tag name>" whose text starts with the value.
"use strict";
const HMI = {
  meta: null, specs: {}, values: {}, session: null, lag: [], messages: 0,
  handlers: [], index: null, faults: [],
};

HMI.api = async function (path, opts) {
  const o = Object.assign({ headers: {} }, opts || {});
  if (o.body !== undefined && typeof o.body !== "string") {
    o.body = JSON.stringify(o.body);
    o.headers["Content-Type"] = "application/json";
  }
  if (HMI.session && HMI.session.csrf && o.method === "POST") {
    o.headers["X-CSRF-Token"] = HMI.session.csrf;
  }
  o.credentials = "same-origin";
  const r = await fetch(path, o);
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  return { status: r.status, body: body };
};

HMI.fmt = function (name, v) {
  const spec = HMI.specs[name];
  if (v === undefined) return "?";
  if (v === null) return "NaN";
  if (!spec) return String(v);
  if (spec.type === "BOOL") return v ? "TRUE" : "FALSE";
  if (spec.type === "REAL" || spec.type === "LREAL") {
    const a = Math.abs(v);
    return v.toFixed(a !== 0 && a < 0.1 ? 4 : 2);
  }
  if (spec.type === "DWORD" || spec.type === "WORD") return v.toString(16).toUpperCase() + "h";
  return String(v);
};

HMI.reindex = function () { HMI.index = null; };

HMI.elementsFor = function (name) {
  if (HMI.index === null) {
    HMI.index = new Map();
    for (const el of document.querySelectorAll("[data-tag],[data-on],[data-alarm]")) {
      for (const key of ["tag", "on", "alarm"]) {
        const n = el.dataset[key];
        if (!n) continue;
        if (!HMI.index.has(n)) HMI.index.set(n, []);
        HMI.index.get(n).push(el);
      }
    }
  }
  return HMI.index.get(name) || [];
};

HMI.show = function (name) {
  const v = HMI.values[name];
  for (const el of HMI.elementsFor(name)) {
    if (el.dataset.tag === name) {
      const spec = HMI.specs[name];
      const unit = el.dataset.unit === "no" || !spec || !spec.unit ? "" : " " + spec.unit;
      el.textContent = HMI.fmt(name, v) + unit;
      el.classList.toggle("bad", HMI.faults.includes(name));
    }
    if (el.dataset.on === name) el.classList.toggle("on", !!v);
    if (el.dataset.alarm === name) el.classList.toggle("alarm", !!v);
  }
};

HMI.onValues = function (fn) { HMI.handlers.push(fn); };

HMI.connect = function () {
  const proto = location.protocol === "https:" ? "wss://" : "ws://";
  const ws = new WebSocket(proto + location.host + "/api/live");
  ws.onmessage = function (ev) {
    const msg = JSON.parse(ev.data);
    HMI.faults = msg.faults || [];
    Object.assign(HMI.values, msg.values);
    for (const name of Object.keys(msg.values)) HMI.show(name);
    for (const fn of HMI.handlers) fn(msg);
    HMI.messages += 1;
    HMI.cycle = msg.cycle;
    HMI.lag.push(Date.now() / 1000 - msg.wall);
    if (HMI.lag.length > 1000) HMI.lag.shift();
    ws.send("ack");  // ready for the next (the server merges what changed meanwhile)
    const st = document.getElementById("link");
    if (st) { st.textContent = "live"; st.className = "ok"; }
  };
  ws.onclose = function () {
    const st = document.getElementById("link");
    if (st) { st.textContent = "no connection"; st.className = "alarm"; }
    setTimeout(HMI.connect, 1000);
  };
};

HMI.mayWrite = function () {
  return !!HMI.session && (HMI.session.role === "operator" || HMI.session.role === "engineer");
};

// write {name: value}; returns {ok, errors}
HMI.write = async function (writes) {
  const r = await HMI.api("/api/write", { method: "POST", body: writes });
  if (r.status === 200) return { ok: true, errors: {} };
  const b = r.body || {};
  let errors = b.errors || {};
  if (Object.keys(errors).length === 0) {
    errors = {};
    for (const n of Object.keys(writes)) errors[n] = b.error || ("HTTP " + r.status);
  }
  return { ok: false, status: r.status, errors: errors };
};

// the value typed for a tag, as JSON: a number, or true/false for BOOL
HMI.parse = function (name, text) {
  const spec = HMI.specs[name];
  const t = text.trim();
  if (spec && spec.type === "BOOL") {
    const u = t.toUpperCase();
    if (u === "TRUE" || u === "1") return true;
    if (u === "FALSE" || u === "0") return false;
    return t;
  }
  if (t === "" || isNaN(Number(t))) return t;  // the server says why it is refused
  return Number(t);
};

HMI.renderSession = function () {
  const bar = document.getElementById("login");
  if (!bar) return;
  bar.textContent = "";
  if (HMI.session && HMI.session.user) {
    const who = document.createElement("span");
    who.id = "who";
    who.textContent = HMI.session.user + " (" + HMI.session.role + ")";
    const out = document.createElement("button");
    out.id = "logout";
    out.textContent = "Log out";
    out.onclick = async function () {
      await HMI.api("/api/logout", { method: "POST" });
      HMI.session = null; HMI.renderSession();
    };
    bar.append(who, out);
  } else {
    const u = document.createElement("input");
    u.id = "user"; u.placeholder = "user"; u.autocomplete = "username";
    const p = document.createElement("input");
    p.id = "password"; p.type = "password"; p.placeholder = "password";
    p.autocomplete = "current-password";
    const b = document.createElement("button");
    b.id = "login-button"; b.textContent = "Log in";
    const msg = document.createElement("span");
    msg.id = "login-error"; msg.className = "reason";
    const go = async function () {
      const r = await HMI.api("/api/login", { method: "POST",
        body: { user: u.value, password: p.value } });
      if (r.status === 200) { HMI.session = r.body; HMI.renderSession(); }
      else msg.textContent = (r.body && r.body.error) || ("HTTP " + r.status);
    };
    b.onclick = go;
    p.onkeydown = function (e) { if (e.key === "Enter") go(); };
    const anon = document.createElement("span");
    anon.id = "who"; anon.textContent = "anonymous (read only)";
    bar.append(anon, u, p, b, msg);
  }
  document.body.classList.toggle("may-write", HMI.mayWrite());
  for (const fn of HMI.sessionHandlers) fn();
};
HMI.sessionHandlers = [];

// a setpoint box: <span class="setpoint" data-write="tag"></span>
HMI.setpointBoxes = function (root) {
  for (const box of (root || document).querySelectorAll("[data-write]")) {
    if (box.dataset.built) continue;
    box.dataset.built = "1";
    const name = box.dataset.write;
    const input = document.createElement("input");
    input.className = "wvalue"; input.size = 7; input.dataset.writeInput = name;
    const b = document.createElement("button");
    b.className = "wbutton"; b.textContent = "Write"; b.dataset.writeButton = name;
    const reason = document.createElement("span");
    reason.className = "reason"; reason.dataset.reasonFor = name;
    const send = async function () {
      reason.textContent = "";
      const r = await HMI.write({ [name]: HMI.parse(name, input.value) });
      reason.textContent = r.ok ? "written" : (r.errors[name] || Object.values(r.errors)[0]);
      reason.classList.toggle("refused", !r.ok);
    };
    b.onclick = send;
    input.onkeydown = function (e) { if (e.key === "Enter") send(); };
    box.append(input, b, reason);
  }
};

HMI.start = async function (page) {
  for (const a of document.querySelectorAll("nav a")) {
    if (a.getAttribute("href") === "/" + page || (page === "overview" && a.getAttribute("href") === "/")) {
      a.classList.add("here");
    }
  }
  const s = await HMI.api("/api/session");
  HMI.session = s.body && s.body.user ? s.body : null;
  HMI.renderSession();
  const m = await HMI.api("/api/meta");
  if (m.status !== 200) {
    const main = document.querySelector("main");
    if (main) main.prepend(Object.assign(document.createElement("p"),
      { className: "reason", textContent: "Log in to see the plant." }));
    HMI.sessionHandlers.push(function () { if (HMI.session) location.reload(); });
    return;
  }
  HMI.meta = m.body;
  for (const t of HMI.meta.tags) HMI.specs[t.name] = t;
  const title = document.getElementById("project");
  if (title) title.textContent = HMI.meta.project;
  if (HMI.pageSetup) HMI.pageSetup();
  HMI.setpointBoxes();
  HMI.reindex();
  HMI.connect();
};
