"use strict";
// The hexapodd panel: a client of the JSON protocol over the WebSocket at /ws, like any
// other client (docs/protocol.md): it reads `info` for the device's schema, subscribes
// to change events throttled by `min_interval` to what a screen needs, and sends the
// same requests a script would. Everything it may not do is refused by the server;
// the page only hides what this connection's role cannot use (docs/panel.md).
(function () {
  const AXES = ["x", "y", "z", "theta", "phi", "psi"];
  const SYMBOL = { x: "x", y: "y", z: "z", theta: "θ", phi: "φ", psi: "ψ" };
  const LINEAR_STEPS = [[0.001, "1 µm"], [0.01, "10 µm"], [0.1, "100 µm"], [1, "1 mm"]];
  const RAD = 180 / Math.PI;
  const ANGULAR_STEPS = [[1e-6 * RAD, "1 µrad"], [1e-5 * RAD, "10 µrad"], [1e-4 * RAD, "100 µrad"], [1e-3 * RAD, "1 mrad"]];
  const OPEN_LIMIT = 1e6;  // mm or deg: a side of a user limit left open (writeLimits)
  const isOpenLimit = (v) => typeof v === "number" && Math.abs(v) >= OPEN_LIMIT;

  const $ = (id) => document.getElementById(id);
  const el = (tag, cls, text) => {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  };
  // The plots' clock: the daemon's (each reading's `time`), run on by the page's own
  // between readings, so that a page busy for a moment still plots when things happened.
  const clock = { server: 0, local: performance.now() / 1000 };
  const now = () => clock.server + (performance.now() / 1000 - clock.local);
  function tick(serverTime) {
    if (typeof serverTime === "number" && serverTime > clock.server) { clock.server = serverTime; clock.local = performance.now() / 1000; }
  }

  // ---- state of the page ------------------------------------------------------
  const S = {
    ws: null, nextId: 1, pending: new Map(), connected: false, retry: 500,
    device: "", role: "none", user: "", info: {}, commands: {}, values: {},
    geometry: null, reach: null, lastState: null, moveStart: null, movePlan: null, lockedByMe: false,
    checkSeq: 0, faultsSeen: null,
  };
  window.hexapodPanel = S;  // for the tests and for a curious engineer's console (S.plots: what was received)

  // ---- the connection -----------------------------------------------------------
  function connect() {
    const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws";
    const ws = new WebSocket(url);
    S.ws = ws;
    ws.onopen = () => { S.connected = true; S.retry = 500; setLink(true); start().catch((e) => log("refused", String(e))); };
    ws.onmessage = (m) => receive(m.data);
    ws.onclose = () => {
      if (S.ws !== ws) return;
      S.connected = false;
      setLink(false);
      for (const [, p] of S.pending) p.resolve({ ok: false, error: { reason: "DISCONNECTED", desc: "the connection closed" } });
      S.pending.clear();
      setTimeout(connect, S.retry);
      S.retry = Math.min(S.retry * 2, 5000);
    };
    ws.onerror = () => {};  // onclose follows and retries
  }

  // Sends one request; resolves with its reply (ok or not), never rejects.
  function ask(op, fields) {
    const id = S.nextId++;
    const request = Object.assign({ id, op }, fields || {});
    if (S.device && request.device === undefined && op !== "login" && op !== "list" && op !== "stats") request.device = S.device;
    return new Promise((resolve) => {
      if (!S.ws || S.ws.readyState !== WebSocket.OPEN) {
        resolve({ ok: false, error: { reason: "DISCONNECTED", desc: "not connected to hexapodd" } });
        return;
      }
      S.pending.set(id, { resolve, request });
      S.ws.send(JSON.stringify(request));
    });
  }

  // A request whose refusal goes to the log (what a person asked for).
  async function act(what, op, fields) {
    const reply = await ask(op, fields);
    if (!reply.ok) log("refused", `${what} refused: ${reply.error.reason}: ${reply.error.desc}`);
    return reply;
  }
  // A command by name; `what` (for the log) defaults to the name. MoveRelative for a jog.
  const command = (name, arg) => {
    if (name.startsWith("jog ")) return act(name, "command", { name: "MoveRelative", arg });
    return act(name, "command", arg === undefined ? { name } : { name, arg });
  };

  // Where the page's time goes (ms), for docs/performance.md and a curious engineer.
  S.perf = { receive: 0, plots: 0, render: 0, messages: 0 };
  function receive(text) {
    const t0 = performance.now();
    try { handle(text); } finally { S.perf.receive += performance.now() - t0; S.perf.messages++; }
  }
  function handle(text) {
    let message;
    try { message = JSON.parse(text); } catch (e) { return; }
    if (message.event) return onEvent(message);
    const pending = S.pending.get(message.id);
    if (!pending) return;
    S.pending.delete(message.id);
    pending.resolve(message);
  }

  // ---- start-up: who am I, what is the device, what to subscribe ------------------
  async function start() {
    const token = sessionStorage.getItem("hexapodd-token");
    if (token) await login(token, true);
    else setRole((await ask("stats")).session);
    const list = await ask("list");
    if (!list.ok) return;
    const wanted = new URLSearchParams(location.search).get("device");
    const names = list.devices.map((d) => d.name);
    S.device = names.includes(wanted) ? wanted : names[0];
    const select = $("device");
    select.replaceChildren(...names.map((n) => { const o = el("option", "", n); o.value = n; return o; }));
    select.value = S.device;
    const info = await ask("info");
    if (!info.ok) return;
    S.info = {};
    for (const a of info.attributes) S.info[a.name] = a;
    S.commands = {};
    for (const c of info.commands) S.commands[c.name] = c;
    buildAxes();
    buildLegs();
    buildFrames();
    const everything = await ask("read");
    if (everything.ok) for (const [name, reading] of Object.entries(everything.values)) apply(name, reading, true);
    if (S.info.geometry) view.setGeometry(S.values.geometry.value);
    const subscriptions = [
      // What moves: 20 a second is smooth on a screen; the estimator runs at 1 kHz.
      { attrs: AXES.concat(["leg_lengths", "machine_position"]).filter((a) => S.info[a]), min_interval: 0.05 },
      { attrs: ["leg_errors"].filter((a) => S.info[a]), min_interval: 0.1 },
      // What a person must see at once.
      { attrs: ["State", "Status", "homed", "limit_switches", "moving"].filter((a) => S.info[a]) },
      { attrs: ["estimate_rate"].filter((a) => S.info[a]), rel_change: 1, min_interval: 1 },
      { attrs: ["user_frame", "object_frame", "user_limits", "pivot", "positions", "move", "faults"].filter((a) => S.info[a]),
        min_interval: 0.25 },
    ];
    for (const s of subscriptions) if (s.attrs.length) await ask("subscribe", Object.assign({ event: "change" }, s));
    refreshReach();
    pollState();
  }

  async function login(token, quiet) {
    const reply = await ask("login", { token });
    if (!reply.ok) {
      sessionStorage.removeItem("hexapodd-token");
      log("refused", `login refused: ${reply.error.desc}`);
      setRole((await ask("stats")).session);
      return false;
    }
    sessionStorage.setItem("hexapodd-token", token);
    setRole({ role: reply.role, user: reply.user });
    if (!quiet) log("info", `logged in as ${reply.user} (${reply.role})`);
    return true;
  }

  function setRole(session) {
    if (!session) return;
    S.role = session.role || "none";
    S.user = session.user || "";
    const role = $("role");
    role.textContent = S.role;
    role.className = "role " + S.role;
    $("user").textContent = S.user ? "as " + S.user : "by address";
    document.body.classList.toggle("observer", S.role !== "operator");
    document.body.classList.toggle("operator", S.role === "operator");
  }

  function setLink(up) {
    const link = $("link");
    link.textContent = up ? "live" : "offline: reconnecting";
    link.className = "fact " + (up ? "good" : "bad");
    if (!up) setState("UNKNOWN", "no connection to hexapodd");
  }

  // ---- values ---------------------------------------------------------------------
  function onEvent(e) {
    if (e.event === "closing") { log("fault", `server closing the connection: ${e.error.desc}`); return; }
    if (e.device !== S.device) return;
    if (e.error) { log("fault", `${e.attr}: ${e.error.reason}: ${e.error.desc}`); return; }
    apply(e.attr, e, false);
  }

  function apply(name, r, initial) {
    const previous = S.values[name];
    S.values[name] = r;
    tick(r.time);
    const t = typeof r.time === "number" ? r.time : now();
    const i = AXES.indexOf(name);
    if (i >= 0) {
      showAxis(name, r);
      (i < 3 ? plots.lin : plots.ang).push(i % 3, t, r.value);
      return;
    }
    switch (name) {
      case "State": {
        const previous = S.lastState;
        S.lastState = r.value;
        setState(r.value, S.values.Status ? S.values.Status.value : "");
        if (!initial && previous && previous !== r.value) {
          log("state-change", `State ${previous} → ${r.value}`);
          if (r.value === "MOVING") beginMove(t);
          if (previous === "MOVING") { endMove(); refreshReach(); }
        }
        if (r.value === "MOVING" && initial) beginMove(t);
        runCheck();
        break;
      }
      case "Status":
        $("status").textContent = r.value;
        $("status").title = r.value;
        if (!initial && S.lastState && S.lastState !== "MOVING" && S.lastState !== "ON") log("info", r.value);
        break;
      case "homed":
        $("homed").textContent = r.value ? "homed" : "not homed";
        $("homed").className = "fact " + (r.value ? "good" : "warn");
        break;
      case "estimate_rate":
        $("rate").textContent = `estimate ${r.value === null ? "–" : Math.round(r.value)} Hz`;
        break;
      case "leg_lengths": showLegs(); recordMove(t); break;
      case "leg_errors":
        showLegs();
        if (Array.isArray(r.value)) r.value.forEach((v, k) => plots.err.push(k, t, v));
        break;
      case "limit_switches": showLegs(); break;
      case "machine_position": if (Array.isArray(r.value)) view.setPose(r.value.map((v) => v || 0)); break;
      // The reach (the bars' green) is from the set point in the user frame: a frame, the
      // pivot or the user limits change it, whoever wrote them, as does each move's end.
      case "user_frame": case "object_frame":
        showFrame(name);
        if (!initial && previous && JSON.stringify(previous.value) !== JSON.stringify(r.value)) {
          breakAxisHistory(t);
          refreshReach();
        }
        break;
      case "pivot":
        if (!initial && previous && JSON.stringify(previous.value) !== JSON.stringify(r.value)) refreshReach();
        break;
      case "moving": showMoving(); break;
      case "user_limits": showLimits(); showAxisBars(); if (!initial) refreshReach(); break;
      case "positions": showPositions(); break;
      case "move": showMove(); break;
      case "faults": showFaults(initial); break;
      default: break;
    }
  }

  // A frame change moves nothing but the axes' numbers: the history's curves break there
  // instead of drawing the change as motion. The axes' events and the frame's come on
  // separate subscriptions (the frame's at most every 0.25 s), so the first readings in
  // the new frame may be in already: the break goes before the largest step of each
  // axis in the last 0.6 s (frames are written at rest, where the axes step only by
  // noise), or at the end when none is larger than a few resolutions.
  function breakAxisHistory(t) {
    AXES.forEach((a, i) => {
      const series = (i < 3 ? plots.lin : plots.ang).series[i % 3];
      const noise = 5 * ((S.info[a] && S.info[a].abs_change) || 1e-6);
      let at = series.t.length, largest = noise;
      for (let k = series.t.length - 1; k >= 1 && series.t[k] >= t - 0.6; k--) {
        const step = Math.abs(series.v[k] - series.v[k - 1]);
        if (step > largest) { largest = step; at = k; }
      }
      series.breakAt(at);
    });
    plots.lin.dirty = plots.ang.dirty = true;
  }

  function setState(state, status) {
    const box = $("state-box");
    box.className = "state " + state;
    $("state").textContent = state;
    if (status !== undefined && status !== "") $("status").textContent = status;
  }

  function decimals(name) {
    const info = S.info[name];
    const m = info && /%\.(\d+)f/.exec(info.format || "");
    return m ? Math.min(7, Number(m[1])) : 4;
  }
  const fmt = (v, name) => (v === null || v === undefined ? "–" : Number(v).toFixed(decimals(name)));

  // ---- the axes ---------------------------------------------------------------------
  const rows = {};
  function buildAxes() {
    const body = $("axes-table").tBodies[0];
    body.replaceChildren();
    for (const a of AXES) {
      const info = S.info[a];
      if (!info) continue;
      const tr = el("tr");
      tr.dataset.axis = a;
      const name = el("td", "axis-name", SYMBOL[a]);
      name.title = info.description;
      const value = el("td", "num value", "–");
      const set = el("td", "num setpoint", "–");
      const unit = el("td", "unit", info.unit);
      const barCell = el("td");
      const bar = el("div", "bar");
      barCell.appendChild(bar);
      const targetCell = el("td");
      targetCell.dataset.needs = "move";
      const target = el("input", "target");
      target.type = "text"; target.inputMode = "decimal"; target.autocomplete = "off";
      target.setAttribute("aria-label", `target of ${a} (${info.unit})`);
      target.dataset.axis = a;
      target.addEventListener("input", scheduleCheck);
      target.addEventListener("keydown", (ev) => { if (ev.key === "Enter") $("move").click(); });
      targetCell.appendChild(target);
      const jog = el("td", "jog");
      jog.dataset.needs = "move";
      for (const sign of [-1, 1]) {
        const b = el("button", "", sign < 0 ? "−" : "+");
        b.type = "button";
        b.dataset.jog = a; b.dataset.sign = String(sign);
        b.title = `jog ${a} by ${sign < 0 ? "−" : "+"}the step`;
        b.addEventListener("click", () => jogAxis(a, sign));
        jog.appendChild(b);
      }
      tr.append(name, value, set, unit, barCell, targetCell, jog);
      body.appendChild(tr);
      rows[a] = { value, set, bar, target };
    }
    const lin = $("jog-linear"), ang = $("jog-angular");
    lin.replaceChildren(...LINEAR_STEPS.map(([v, l]) => { const o = el("option", "", l); o.value = String(v); return o; }));
    ang.replaceChildren(...ANGULAR_STEPS.map(([v, l]) => { const o = el("option", "", l); o.value = String(v); return o; }));
    lin.value = "0.01"; ang.value = String(ANGULAR_STEPS[1][0]);
  }

  function showAxis(a, r) {
    const row = rows[a];
    if (!row) return;
    row.value.textContent = fmt(r.value, a);
    row.value.className = "num value q-" + r.quality;
    row.value.title = r.quality;
    row.set.textContent = fmt(r.w_value, a);
    row.target.placeholder = fmt(r.w_value, a);
    showAxisBar(a);
  }
  function showAxisBars() { AXES.forEach(showAxisBar); }

  // An axis is shown moving (its row marked) only when the device's `moving` says it
  // changes along the present path: a z move leaves x's row as it is.
  function showMoving() {
    const m = S.values.moving && S.values.moving.value;
    AXES.forEach((a, i) => {
      const tr = rows[a] && rows[a].value.parentElement;
      if (tr) tr.classList.toggle("moving", Array.isArray(m) && m[i] === true);
    });
  }

  // The machine's range, the user's limits (dashed), the reach from the set point
  // (green), the value (white) and the set point (blue triangle).
  function showAxisBar(a) {
    const row = rows[a], info = S.info[a];
    if (!row || !info) return;
    // The bar's scale is the static machine range (machine_min_value where the device's
    // min_value follows the pose, issue 26): the reach moves on it, the scale does not.
    const lo = info.machine_min_value !== undefined ? info.machine_min_value : info.min_value;
    const hi = info.machine_max_value !== undefined ? info.machine_max_value : info.max_value;
    // An axis with no range in the user frame (a rotated frame mixes machine axes) has no bar.
    const ranged = lo !== null && lo !== undefined && hi !== null && hi !== undefined;
    row.bar.style.visibility = ranged ? "" : "hidden";
    if (!ranged) return;
    const pos = (v) => `${Math.max(0, Math.min(100, (v - lo) / (hi - lo) * 100))}%`;
    const bar = row.bar;
    if (!row.parts) {  // made once, then only moved: this runs at every event of the axis
      row.parts = { zero: el("div", "zero"), user: el("div", "user"), reach: el("div", "reach"), set: el("div", "set"), mark: el("div", "mark") };
      bar.replaceChildren(...Object.values(row.parts));
    }
    const p = row.parts;
    p.zero.style.left = pos(0);
    let title = `range ${lo} … ${hi} ${info.unit}`;
    const limits = S.values.user_limits && S.values.user_limits.value && S.values.user_limits.value[a];
    p.user.hidden = !Array.isArray(limits);
    if (Array.isArray(limits)) {
      p.user.style.left = pos(limits[0]);
      p.user.style.width = `calc(${pos(limits[1])} - ${pos(limits[0])})`;
      const side = (v) => (isOpenLimit(v) ? "open" : String(v));
      title += ` · user limits ${side(limits[0])} … ${side(limits[1])}`;
    }
    const reach = S.reach && S.reach[a];
    p.reach.hidden = !Array.isArray(reach);
    if (Array.isArray(reach)) {
      p.reach.style.left = pos(reach[0]);
      p.reach.style.width = `calc(${pos(reach[1])} - ${pos(reach[0])})`;
      title += ` · reach now ${reach[0].toFixed(decimals(a))} … ${reach[1].toFixed(decimals(a))}`;
    }
    const v = S.values[a];
    const known = (x) => x !== null && x !== undefined;
    p.set.hidden = !(v && known(v.w_value));
    if (!p.set.hidden) p.set.style.left = pos(v.w_value);
    p.mark.hidden = !(v && known(v.value));
    if (!p.mark.hidden) p.mark.style.left = pos(v.value);
    if (bar.title !== title) bar.title = title;
  }

  // The reach from the set point, and the axes' ranges in the user frame (info: a frame
  // change moves the machine range in it), as the device has them now.
  async function refreshReach() {
    if (!S.commands.Reach) return;
    const [reply, info] = await Promise.all([ask("command", { name: "Reach" }), ask("info", { attrs: AXES.filter((a) => S.info[a]) })]);
    S.reach = reply.ok ? reply.result : null;
    if (info.ok) for (const a of info.attributes) S.info[a.name] = a;
    showAxisBars();
  }

  // ---- the move form: CheckMove as you type, then Move ------------------------------
  let checkTimer = null;
  function scheduleCheck() {
    clearTimeout(checkTimer);
    checkTimer = setTimeout(runCheck, 120);
  }
  function targets() {
    const arg = {};
    let bad = null;
    for (const a of AXES) {
      const row = rows[a];
      if (!row) continue;
      const text = row.target.value.trim();
      row.target.classList.remove("bad");
      if (!text) continue;
      const v = Number(text.replace(",", "."));
      if (!isFinite(v)) { row.target.classList.add("bad"); bad = `${a}: '${text}' is not a number`; continue; }
      arg[a] = v;
    }
    return { arg, bad };
  }
  async function runCheck() {
    const box = $("check"), go = $("move");
    const { arg, bad } = targets();
    const seq = ++S.checkSeq;
    if (bad) { box.className = "check bad"; box.textContent = bad; go.disabled = true; return; }
    if (!Object.keys(arg).length) {
      box.className = "check idle"; box.textContent = "type a target: it is checked as you type"; go.disabled = true; return;
    }
    const reply = await ask("command", { name: "CheckMove", arg });
    if (seq !== S.checkSeq) return;  // the form changed since: a newer check is on its way
    box.replaceChildren();
    if (!reply.ok) {
      box.className = "check bad";
      box.textContent = `${reply.error.reason}: ${reply.error.desc}`;
      go.disabled = true;
      return;
    }
    const r = reply.result;
    if (r.reachable && r.can_start_now !== false) {
      box.className = "check ok";
      box.textContent = `reachable · planned ${r.duration_s !== undefined ? r.duration_s.toFixed(3) + " s" : "–"}`;
      go.disabled = false;
    } else if (r.reachable) {
      box.className = "check bad";
      box.textContent = `reachable, but not now: ${r.refusal || ""}`;
      go.disabled = true;
    } else {
      box.className = "check bad";
      box.appendChild(el("div", "", `unreachable: ${r.reasons.length} reason${r.reasons.length === 1 ? "" : "s"}`));
      const ul = el("ul");
      for (const reason of r.reasons) ul.appendChild(el("li", "", reason));
      box.appendChild(ul);
      go.disabled = true;
    }
  }
  async function move() {
    const { arg, bad } = targets();
    if (bad || !Object.keys(arg).length) return;
    $("move").disabled = true;
    const reply = await command("MoveTo", arg);
    if (reply.ok) {
      log("info", reply.result && reply.result.message ? reply.result.message : "moving");
      for (const a of AXES) if (rows[a]) rows[a].target.value = "";
    }
    runCheck();
  }
  function jogAxis(a, sign) {
    const step = Number($(a === "x" || a === "y" || a === "z" ? "jog-linear" : "jog-angular").value);
    command(`jog ${a}`, { [a]: sign * step }).then((r) => { if (r.ok && r.result && r.result.message) log("info", r.result.message); });
  }

  // ---- the legs -----------------------------------------------------------------------
  const legRows = [];
  function buildLegs() {
    const body = $("legs-table").tBodies[0];
    body.replaceChildren();
    legRows.length = 0;
    for (let i = 0; i < 6; i++) {
      const tr = el("tr");
      const bar = el("div", "bar");
      const cells = { length: el("td", "num", "–"), delta: el("td", "num", "–"), error: el("td", "num", "–"), switches: el("td", "", "") };
      const barCell = el("td"); barCell.appendChild(bar);
      tr.append(el("th", "", String(i + 1)), cells.length, cells.delta, barCell, cells.error, cells.switches);
      body.appendChild(tr);
      legRows.push(Object.assign(cells, { bar }));
    }
  }
  function showLegs() {
    const g = S.geometry || (S.values.geometry && S.values.geometry.value);
    S.geometry = g;
    const lengths = S.values.leg_lengths && S.values.leg_lengths.value;
    const errors = S.values.leg_errors && S.values.leg_errors.value;
    const switches = S.values.limit_switches && S.values.limit_switches.value;
    const deltas = [];
    for (let i = 0; i < 6; i++) {
      const row = legRows[i];
      if (!row) continue;
      const length = lengths ? lengths[i] : null;
      const delta = g && length !== null ? length - g.length_at_zero_mm[i] : null;
      deltas.push(delta || 0);
      row.length.textContent = length === null ? "–" : length.toFixed(4);
      row.delta.textContent = delta === null ? "–" : delta.toFixed(4);
      row.error.textContent = errors && errors[i] !== null ? errors[i].toFixed(3) : "–";
      const sw = switches ? switches[i] : "none";
      if (row.sw !== sw) row.switches.replaceChildren(el("span", sw === "reverse" ? "sw-on" : "sw-off", "R"), document.createTextNode(" "),
                                   el("span", sw === "forward" ? "sw-on" : "sw-off", "F"));
      row.sw = sw;
      row.switches.title = sw === "none" ? "no limit switch active" : `${sw} limit switch active`;
      if (g && delta !== null) strokeBar(row.bar, i, delta, g);
    }
    if (g) view.setDeltas(deltas);
  }
  function strokeBar(bar, i, delta, g) {
    const lo = g.reverse_limit_switch_mm[i], hi = g.forward_limit_switch_mm[i];
    const pos = (v) => Math.max(0, Math.min(100, (v - lo) / (hi - lo) * 100));
    const limit = delta >= 0 ? g.stroke_max_mm[i] : g.stroke_min_mm[i];
    const use = limit ? delta / limit : 0;
    if (!bar.parts) {  // made once, then only moved
      bar.parts = { zero: el("div", "zero"), low: el("div", "switch"), high: el("div", "switch"), fill: el("div", "fill") };
      bar.replaceChildren(...Object.values(bar.parts));
      bar.parts.zero.style.left = pos(0) + "%";
      bar.parts.low.style.left = pos(g.stroke_min_mm[i]) + "%";
      bar.parts.high.style.left = pos(g.stroke_max_mm[i]) + "%";
    }
    bar.title = `delta ${delta.toFixed(4)} mm: ${(use * 100).toFixed(1)} % of the stroke (${g.stroke_min_mm[i]} … ${g.stroke_max_mm[i]} mm; switches at ${lo} and ${hi} mm)`;
    const a = pos(Math.min(0, delta)), b = pos(Math.max(0, delta));
    const fill = bar.parts.fill;
    fill.style.left = a + "%";
    fill.style.width = Math.max(0.6, b - a) + "%";
    fill.style.background = "#" + window.HexView3D.strokeColour(use).toString(16).padStart(6, "0");
  }

  // ---- the last move against its plan ---------------------------------------------------
  function beginMove(t) {
    S.moveStart = t;
    plots.move.clear();
    S.movePlan = null;
    S.moveFrom = null;
    $("move-summary").textContent = "moving…";
  }
  function recordMove(t) {
    if (S.moveStart === null || S.lastState !== "MOVING" || !S.geometry) return;
    const lengths = S.values.leg_lengths.value;
    if (!Array.isArray(lengths)) return;
    for (let i = 0; i < 6; i++) plots.move.push(i, t - S.moveStart, lengths[i] - S.geometry.length_at_zero_mm[i]);
  }
  function endMove() {
    if (S.moveStart === null) return;
    S.moveTook = now() - S.moveStart;
    showMove();
  }
  // The plan's legs as trapezoids of the plan's duration and top speed: each leg goes
  // from start_mm to end_mm in duration_s, at most max_speed_mm_s.
  function showMove() {
    const m = S.values.move && S.values.move.value;
    if (!m || !m.plan || !m.plan.legs) return;
    // A page opened after the move shows its plan and outcome; the measured curves come
    // from the events of a move the page sees.
    const before = S.moveStart === null;
    const plan = m.plan, T = plan.duration_s;
    if (S.movePlan !== plan.duration_s) {
      S.movePlan = plan.duration_s;
      plan.legs.forEach((leg, i) => {
        const series = plots.move.series[6 + i];
        series.clear();
        const D = leg.end_mm - leg.start_mm, v = Math.max(1e-9, leg.max_speed_mm_s);
        const dir = Math.sign(D), d = Math.abs(D);
        const accel = v * T > d ? v * v / (v * T - d) : 4 * d / (T * T);
        const ta = Math.min(T / 2, v / accel);
        const vp = accel * ta;
        for (let k = 0; k <= 60; k++) {
          const t = T * k / 60;
          let s;
          if (t < ta) s = 0.5 * accel * t * t;
          else if (t > T - ta) s = d - 0.5 * accel * (T - t) * (T - t);
          else s = 0.5 * accel * ta * ta + vp * (t - ta);
          series.t.push(t); series.v.push(leg.start_mm + dir * Math.min(d, s));
        }
      });
      plots.move.dirty = true;
    }
    const parts = [`planned ${T.toFixed(3)} s`];
    if (m.result) parts.push(m.result);
    if (m.max_leg_error_um !== undefined) parts.push(`max leg error ${m.max_leg_error_um.toFixed(2)} µm`);
    if (plan.limiting_leg !== undefined) parts.push(`limited by leg ${plan.limiting_leg} (${plan.limiting_quantity})`);
    if (before) parts.push("before this page opened: plan only");
    $("move-summary").textContent = parts.join(" · ");
  }

  // ---- frames, user limits, stored positions ----------------------------------------------
  const frameInputs = {}, limitInputs = { min: {}, max: {} };
  function buildFrames() {
    for (const tr of document.querySelectorAll("#frames-table tbody tr")) {
      tr.querySelectorAll("td").forEach((td) => td.remove());
      const frame = tr.dataset.frame, bound = tr.dataset.limits;
      const inputs = [];
      AXES.forEach((a) => {
        const td = el("td");
        const input = el("input");
        input.type = "text"; input.inputMode = "decimal"; input.autocomplete = "off";
        input.dataset.needs = "configure";
        input.setAttribute("aria-label", `${frame || "user " + bound} ${a}`);
        const text = el("span", "ro-text", "");
        td.append(input, text);
        tr.appendChild(td);
        inputs.push({ input, text, td });
      });
      const actions = el("td");
      actions.dataset.needs = "configure";
      const applyButton = el("button", "", "Apply");
      applyButton.type = "button";
      actions.appendChild(applyButton);
      if (frame) {
        frameInputs[frame] = inputs;
        applyButton.title = `write ${frame} (at rest; the platform stays where it is)`;
        applyButton.addEventListener("click", () => writeFrame(frame));
      } else {
        AXES.forEach((a, i) => { limitInputs[bound][a] = inputs[i]; });
        if (bound === "min") { applyButton.title = "write user_limits (an empty box is no limit on that side; an axis with both empty has none)"; applyButton.addEventListener("click", writeLimits); }
        else { applyButton.textContent = "Clear"; applyButton.title = "no user limits"; applyButton.addEventListener("click", () => act("clear user limits", "write", { attr: "user_limits", value: {} })); }
      }
      tr.appendChild(actions);
    }
    $("save-position").onsubmit = async (ev) => {
      ev.preventDefault();
      const name = $("position-name").value.trim();
      if (!name) return;
      const reply = await command("SavePosition", name);
      if (reply.ok) { $("position-name").value = ""; log("info", `saved position ${name}`); }
    };
  }
  function setCell(cell, v, decimalsOf) {
    const text = v === null || v === undefined ? "" : Number(v).toFixed(decimalsOf);
    cell.text.textContent = text === "" ? "–" : text;
    if (document.activeElement !== cell.input) cell.input.value = text;
  }
  function showFrame(frame) {
    const v = S.values[frame] && S.values[frame].value;
    if (!Array.isArray(v) || !frameInputs[frame]) return;
    frameInputs[frame].forEach((cell, i) => setCell(cell, v[i], i < 3 ? 4 : 6));
    const identity = (S.values.user_frame ? S.values.user_frame.value : []).every((x) => Math.abs(x) < 1e-12) &&
                     (S.values.object_frame ? S.values.object_frame.value : []).every((x) => Math.abs(x) < 1e-12);
    $("frame-hint").textContent = identity ? "user frame = machine frame" : "in the user frame (frames below)";
  }
  function showLimits() {
    const limits = (S.values.user_limits && S.values.user_limits.value) || {};
    AXES.forEach((a, i) => {
      const l = limits[a];
      setCell(limitInputs.min[a], Array.isArray(l) && !isOpenLimit(l[0]) ? l[0] : null, i < 3 ? 4 : 6);
      setCell(limitInputs.max[a], Array.isArray(l) && !isOpenLimit(l[1]) ? l[1] : null, i < 3 ? 4 : 6);
    });
  }
  function writeFrame(frame) {
    const values = frameInputs[frame].map((c) => Number(c.input.value.replace(",", ".")));
    if (values.some((v) => !isFinite(v))) { log("refused", `${frame}: six numbers are needed`); return; }
    act(`write ${frame}`, "write", { attr: frame, value: values }).then((r) => { if (r.ok) { log("info", `${frame} written`); refreshReach(); } });
  }
  // user_limits holds two finite numbers per axis (docs/frames.md): the device has no
  // one-sided limit. A box left empty is no limit on that side, so it is sent as
  // OPEN_LIMIT (mm or deg), beyond any pose in any frame, and shown empty again. (The
  // axis' machine range would not do: it is the machine frame's, and in a shifted or
  // rotated user frame it would cut the axis where the user asked for nothing.)
  function writeLimits() {
    const value = {}, open = [];
    for (const a of AXES) {
      const lo = limitInputs.min[a].input.value.trim(), hi = limitInputs.max[a].input.value.trim();
      if (!lo && !hi) continue;
      const bound = (text, side) => {
        if (!text) { open.push(`${a} ${side}`); return side === "min" ? -OPEN_LIMIT : OPEN_LIMIT; }
        return Number(text.replace(",", "."));
      };
      const range = [bound(lo, "min"), bound(hi, "max")];
      const bad = [lo, hi].find((text, k) => text && !isFinite(range[k]));
      if (bad !== undefined) { log("refused", `user limits not written: ${a}: '${bad}' is not a number`); return; }
      value[a] = range;
    }
    act("write user_limits", "write", { attr: "user_limits", value }).then((r) => {
      if (r.ok) log("info", "user limits written" + (open.length ? ` (no limit on ${open.join(", ")}: sent as ±${OPEN_LIMIT})` : ""));
    });
  }
  function showPositions() {
    const list = $("positions");
    const positions = (S.values.positions && S.values.positions.value) || {};
    const names = Object.keys(positions).sort();
    if (!names.length) { list.replaceChildren(el("li", "empty", "no stored positions")); return; }
    list.replaceChildren(...names.map((name) => {
      const p = positions[name];
      const li = el("li");
      const pose = Array.isArray(p.pose) ? p.pose : AXES.map((a) => (p.pose || {})[a]);
      li.append(el("span", "name", name), el("span", "pose", pose.map((v, i) => (v === undefined || v === null ? "–" : Number(v).toFixed(i < 3 ? 4 : 5))).join("  ")));
      const go = el("button", "go", "Go"); go.type = "button"; go.dataset.needs = "move"; go.title = `GotoPosition ${name}`;
      go.addEventListener("click", () => command("GotoPosition", name));
      const forget = el("button", "", "Delete"); forget.type = "button"; forget.dataset.needs = "configure";
      forget.addEventListener("click", () => command("DeletePosition", name));
      li.append(go, forget);
      return li;
    }));
  }
  function showFaults(initial) {
    const faults = (S.values.faults && S.values.faults.value) || [];
    if (S.faultsSeen === null || initial) { S.faultsSeen = faults.length; if (!initial) return; }
    for (const f of faults.slice(S.faultsSeen)) log("fault", `fault (${f.kind}): ${f.cause}`);
    S.faultsSeen = faults.length;
  }

  // ---- the lock ---------------------------------------------------------------------------
  async function pollState() {
    const reply = await ask("state");
    if (reply.ok) {
      const lock = $("lock");
      if (reply.locked_by) {
        lock.textContent = S.lockedByMe ? "locked by this panel" : `locked by ${reply.locked_by}`;
        lock.className = "fact warn";
      } else { lock.textContent = "unlocked"; lock.className = "fact"; S.lockedByMe = false; }
      $("lock-toggle").textContent = S.lockedByMe ? "Unlock" : "Lock";
    }
    if (S.connected) setTimeout(pollState, 2000);
  }

  // ---- the log ------------------------------------------------------------------------------
  function log(kind, text) {
    const list = $("log");
    const li = el("li", kind);
    const time = el("time", "", new Date().toLocaleTimeString([], { hour12: false }));
    li.append(time, document.createTextNode(text));
    list.prepend(li);
    while (list.children.length > 300) list.lastChild.remove();
  }

  // ---- wiring -------------------------------------------------------------------------------
  const view = new window.HexView3D.View3D($("view3d"));
  const Plot = window.HexPlot.Plot;
  const plots = {
    lin: new Plot($("plot-lin"), { title: "x y z", unit: "mm", names: ["x", "y", "z"] }),
    ang: new Plot($("plot-ang"), { title: "θ φ ψ", unit: "deg", names: ["θ", "φ", "ψ"] }),
    err: new Plot($("plot-err"), { title: "leg errors", unit: "µm", names: ["1", "2", "3", "4", "5", "6"] }),
    move: new Plot($("plot-move"), { title: "leg deltas: measured, plan dashed", unit: "mm", x: "seconds",
      names: ["1", "2", "3", "4", "5", "6", "", "", "", "", "", ""], dashed: [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1],
      colours: ["#4fb3ff", "#3ecf6e", "#f2c94c", "#ff8a3d", "#c78bff", "#ff6fa8", "#4fb3ff", "#3ecf6e", "#f2c94c", "#ff8a3d", "#c78bff", "#ff6fa8"] }),
  };
  const setSpan = () => { for (const k of ["lin", "ang", "err"]) plots[k].span = Number($("history-span").value); };
  S.plots = plots;
  $("history-span").addEventListener("change", setSpan);
  setSpan();
  setInterval(() => {
    const t0 = performance.now(), t = now();
    for (const p of Object.values(plots)) p.draw(t);
    S.perf.plots += performance.now() - t0;
  }, 200);

  // Stop and Abort act when the button goes down, as a hardware stop button does, not
  // when it comes up again (a click); a click without a press first (the keyboard) acts too.
  for (const [id, name] of [["stop", "Stop"], ["abort", "Abort"]]) {
    let pressed = 0;
    const halt = () => {
      const at = performance.now(), pressed = Date.now();  // how long from the press to the daemon's reply: S.lastHalt
      command(name).then((r) => {
        S.lastHalt = { name, ok: r.ok, ms: performance.now() - at, pressed_epoch_ms: pressed };
        if (r.ok) log("state-change", `${name}: ${r.result || "done"} (${S.lastHalt.ms.toFixed(0)} ms)`);
      });
    };
    $(id).addEventListener("pointerdown", (ev) => { if (ev.button === 0) { pressed = performance.now(); halt(); } });
    $(id).addEventListener("click", () => { if (performance.now() - pressed > 1000) halt(); pressed = 0; });
  }
  for (const b of document.querySelectorAll("[data-command]"))
    b.addEventListener("click", () => command(b.dataset.command).then((r) => { if (r.ok) log("info", `${b.dataset.command}: ${typeof r.result === "string" ? r.result : "done"}`); }));
  $("move").addEventListener("click", move);
  $("clear-targets").addEventListener("click", () => { for (const a of AXES) if (rows[a]) rows[a].target.value = ""; runCheck(); });
  $("lock-toggle").addEventListener("click", async () => {
    const reply = await act(S.lockedByMe ? "unlock" : "lock", S.lockedByMe ? "unlock" : "lock");
    if (reply.ok) { S.lockedByMe = !S.lockedByMe; log("info", S.lockedByMe ? `locked ${reply.device}` : `unlocked ${reply.device}`); }
  });
  $("login").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const token = $("token").value.trim();
    if (!token) return;
    $("token").value = "";
    await login(token, false);
  });
  $("exaggeration").addEventListener("change", (e) => view.setExaggeration(Number(e.target.value)));
  $("view-reset").addEventListener("click", () => view.resetView());
  $("device").addEventListener("change", (e) => { location.search = "?device=" + encodeURIComponent(e.target.value); });
  view.setExaggeration(Number($("exaggeration").value));
  $("footer-info").textContent = location.host;
  log("info", "panel loaded");
  connect();
})();
