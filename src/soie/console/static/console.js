// soie console: the session's state, its traces (canvas, last 10 s) and its controls.
// Everything it needs comes from this console's own server, with its token.
"use strict";
(function () {
  const token = new URLSearchParams(location.search).get("token") || "";
  const KEEP_S = 10;
  const traces = { t: [], target_deg: [], robot_deg: [], human_deg: [], torque_Nm: [], lambda: [] };
  const emg = { t: [], flexor: [], extensor: [] };
  const stats = { samples: 0, messages: 0, states: 0, frames: 0 };
  window.soieConsole = { traces, emg, stats, state: null };
  let ws = null;
  let armedUntil = 0;

  function $(id) { return document.getElementById(id); }
  function text(id, v) { $(id).textContent = v === null || v === undefined ? "-" : String(v); }

  function trim(buf, keys, newest) {
    let i = 0;
    while (i < buf.t.length && buf.t[i] < newest - KEEP_S) i++;
    if (i > 0) keys.forEach((k) => buf[k].splice(0, i));
  }

  function onSamples(m) {
    const keys = Object.keys(traces);
    for (let i = 0; i < m.t.length; i++) keys.forEach((k) => traces[k].push(m[k][i]));
    stats.samples += m.t.length;
    if (traces.t.length) trim(traces, keys, traces.t[traces.t.length - 1]);
    if (m.emg) {
      const ek = Object.keys(emg);
      for (let i = 0; i < m.emg.t.length; i++) ek.forEach((k) => emg[k].push(m.emg[k][i]));
      if (emg.t.length) trim(emg, ek, emg.t[emg.t.length - 1]);
    }
  }

  let shownState = null;
  function onState(s) {
    window.soieConsole.state = s;
    stats.states++;
    // A control's answer ("pausing after the current trial") describes the state it was
    // given in: it goes when the session's state moves on.
    if (shownState !== null && s.state !== shownState) text("answer", "");
    shownState = s.state;
    text("session_id", s.session_id);
    text("participant", s.participant);
    text("state", s.alive ? s.state : "not running (" + s.state + ")");
    text("phase", s.phase);
    const n = s.trial_index === null ? "-" : s.trial_index + 1;
    text("trial", n + " / " + (s.trials_total === null ? "-" : s.trials_total));
    document.body.dataset.trial = s.trial_index === null ? "" : String(s.trial_index);
    document.body.dataset.state = s.state;
    text("block", s.block);
    text("controller", s.controller);
    text("condition", s.condition);
    text("countdown", s.countdown_s === null ? "-" : s.countdown_s.toFixed(1) + " s");
    ["completed", "expected", "invalid", "corrupt"].forEach((k) => text(k, s.store[k]));
    $("rec").className = "rec " + (s.recording ? "on" : "off");
    ["pause", "resume", "abort", "invalidate"].forEach((a) => {
      $(a).disabled = s.valid_actions.indexOf(a) < 0;
    });
    const rows = s.streams.map((r) => {
      const cls = r.status === "present" || r.status === "link" ? "ok"
        : r.status === "lost" ? "bad" : "none";
      let d = "";
      if (r.stream === "emg" && r.name) {
        d = r.name + ": " + fmt(r.rate_hz) + " / " + fmt(r.nominal_hz) + " Hz, newest " +
          fmt(r.age_s, 2) + " s ago, " + r.missing + " missing";
      } else if (r.stream === "device") {
        d = "lost " + r.lost + ", malformed " + r.malformed + ", late " + r.late +
          ", watchdog trips " + r.watchdog_trips;
      } else if (r.stream === "display" && r.status !== "none") {
        d = r.frames + " frames, " + r.dropped + " dropped, " + fmt(r.refresh_hz) + " Hz";
      }
      return "<tr><td>" + r.stream + "</td><td class='" + cls + "'>" + r.status +
        "</td><td>" + esc(d) + "</td></tr>";
    });
    $("streams").innerHTML = rows.join("");
    $("log").innerHTML = s.log.slice().reverse().map((l) =>
      "<li class='" + l.kind + "'>" + new Date(l.time_unix * 1000).toLocaleTimeString() +
      " " + esc(l.text) + "</li>").join("");
  }

  function fmt(v, d) { return v === null || v === undefined ? "-" : Number(v).toFixed(d || 0); }
  function esc(s) {
    return String(s).replace(/[&<>'"]/g, (c) => "&#" + c.charCodeAt(0) + ";");
  }

  function plot(id, buf, series) {
    const c = $(id);
    const g = c.getContext("2d");
    g.clearRect(0, 0, c.width, c.height);
    g.fillStyle = "#6b7489";
    g.font = "11px sans-serif";
    g.fillText(c.dataset.label, 6, 12);
    if (!buf.t.length) return;
    const t1 = buf.t[buf.t.length - 1];
    let lo = Infinity, hi = -Infinity;
    series.forEach(([k]) => buf[k].forEach((v) => {
      if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    }));
    if (!isFinite(lo)) return;
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = 16, h = c.height - pad - 4;
    const x = (t) => (c.width - 40) * (1 - (t1 - t) / KEEP_S) + 34;
    const y = (v) => pad + h * (1 - (v - lo) / (hi - lo));
    g.fillText(hi.toPrecision(3), 2, pad + 8);
    g.fillText(lo.toPrecision(3), 2, pad + h);
    series.forEach(([k, colour]) => {
      g.strokeStyle = colour;
      g.lineWidth = 1.4;
      g.beginPath();
      let pen = false;
      for (let i = 0; i < buf.t.length; i++) {
        const v = buf[k][i];
        if (v === null) { pen = false; continue; }
        if (pen) g.lineTo(x(buf.t[i]), y(v)); else g.moveTo(x(buf.t[i]), y(v));
        pen = true;
      }
      g.stroke();
    });
  }

  function draw() {
    plot("plot-angle", traces,
      [["target_deg", "#7f8c8d"], ["robot_deg", "#2471a3"], ["human_deg", "#d35400"]]);
    plot("plot-torque", traces, [["torque_Nm", "#27ae60"]]);
    plot("plot-lambda", traces, [["lambda", "#8e44ad"]]);
    plot("plot-emg", emg, [["flexor", "#c0392b"], ["extensor", "#2e86c1"]]);
    stats.frames++;
    if (armedUntil && Date.now() > armedUntil) disarm();
    requestAnimationFrame(draw);
  }

  function connect() {
    const proto = location.protocol === "https:" ? "wss://" : "ws://";
    ws = new WebSocket(proto + location.host + "/ws?token=" + encodeURIComponent(token));
    ws.onopen = () => { text("conn", "connected"); };
    ws.onclose = () => { text("conn", "disconnected: retrying"); setTimeout(connect, 1000); };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      stats.messages++;
      if (m.type === "samples") onSamples(m);
      else if (m.type === "state") onState(m);
      else if (m.type === "control" || m.type === "error") text("answer", m.message);
    };
  }

  function send(action) {
    const note = action === "invalidate" ? $("note").value : "";
    fetch("/api/control", {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-Soie-Token": token },
      body: JSON.stringify({ action: action, note: note }),
    }).then((r) => r.json()).then((b) => text("answer", (b.ok ? "" : "refused: ") + b.message))
      .catch((e) => text("answer", "no answer: " + e));
  }

  function disarm() { armedUntil = 0; $("abort").classList.remove("armed"); $("abort").textContent = "Abort"; }

  $("pause").onclick = () => send("pause");
  $("resume").onclick = () => send("resume");
  $("invalidate").onclick = () => send("invalidate");
  $("abort").onclick = () => {
    // Abort asks for a confirmation: a second click within 5 s.
    if (!armedUntil) {
      armedUntil = Date.now() + 5000;
      $("abort").classList.add("armed");
      $("abort").textContent = "Click again to abort";
      return;
    }
    disarm();
    send("abort");
  };
  connect();
  requestAnimationFrame(draw);
})();
