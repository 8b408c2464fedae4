// DISCO cell console: one event stream in, two POSTs out (goal, stop). Every text from the cell
// or the user goes into the page through textContent, never as HTML.
"use strict";
(function () {
  const params = new URLSearchParams(location.search);
  if (params.get("token")) sessionStorage.setItem("disco-token", params.get("token"));
  const token = sessionStorage.getItem("disco-token") || "";
  const withToken = (url) => token ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token) : url;
  const $ = (id) => document.getElementById(id);
  const el = (tag, cls, text) => { const e = document.createElement(tag); if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text; return e; };
  let state = null;
  const cams = {};

  function post(path, body) {
    return fetch(withToken(path), { method: "POST", headers: { "Content-Type": "application/json",
      "X-Disco-Token": token }, body: JSON.stringify(body || {}) })
      .then((r) => r.json().then((j) => ({ status: r.status, body: j })));
  }

  function stop() {
    $("stop").classList.add("pressed");
    post("api/stop").then((r) => { $("detail").textContent = "STOP: " + (r.body.message || "");
      $("stop").classList.remove("pressed"); },
      () => $("stop").classList.remove("pressed"));
  }

  $("stop").addEventListener("click", stop);
  document.addEventListener("keydown", (ev) => {
    const typing = ev.target && ev.target.tagName === "INPUT";
    if (ev.key === "Escape" || (ev.key === " " && !typing)) { ev.preventDefault(); stop(); }
  });

  $("goal-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const execute = !(ev.submitter && ev.submitter.value === "plan");
    const instruction = $("instruction").value.trim();
    if (!instruction) return;
    post("api/goal", { instruction, execute }).then((r) => {
      if (r.status >= 300) showResult({ success: false, error: "NOT SENT", message: r.body.error || "" });
    });
  });

  function showResult(res) {
    const box = $("result");
    box.replaceChildren();
    if (!res) { box.className = ""; box.removeAttribute("data-code"); return; }
    box.className = res.success ? "ok" : "fail";
    box.dataset.code = res.error;
    box.append(el("span", "code", res.success ? "SUCCESS" : res.error), el("span", "msg", res.message));
  }

  function renderStages(s) {
    const ol = $("stages");
    if (ol.children.length !== s.stages.length) {
      ol.replaceChildren(...s.stages.map((n) => { const li = el("li", "", n); li.dataset.stage = n; return li; }));
    }
    const marks = s.goal ? s.goal.stages : {}, reached = s.goal ? s.goal.reached : {};
    for (const li of ol.children) {
      const name = li.dataset.stage, m = marks[name] || "pending";
      li.className = m; li.dataset.state = m;
      li.replaceChildren(el("span", "", name));
      if (name in reached) { li.dataset.reached = String(reached[name]); li.append(el("small", "", reached[name].toFixed(1) + " s")); }
      else { delete li.dataset.reached; }
    }
  }

  function renderHistory(s) {
    $("history").replaceChildren(...s.history.map((h) => {
      const li = el("li", h.success ? "ok" : "fail");
      li.append(el("b", "", (h.success ? "SUCCESS" : h.error) + " "), el("span", "", "“" + h.instruction + "”"),
        el("span", "muted", (h.execute ? " execute" : " plan only") + ": " + h.message));
      return li;
    }));
  }

  function camera(name) {
    if (cams[name]) return cams[name];
    const box = el("div", "cam"); box.dataset.camera = name;
    const img = new Image(); img.alt = name + " camera";
    const canvas = el("canvas");
    box.append(img, canvas, el("span", "name", name));
    $("cameras").append(box);
    const c = cams[name] = { box, img, canvas, seq: -1, loading: false };
    img.addEventListener("load", () => { c.loading = false; draw(name); });
    img.addEventListener("error", () => { c.loading = false; });
    return c;
  }

  function lines(ctx, segs, color, width) {
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    for (const s of segs) { ctx.moveTo(s[0], s[1]); ctx.lineTo(s[2], s[3]); }
    ctx.stroke();
  }

  function draw(name) {
    const c = cams[name]; const info = state && state.cameras[name];
    if (!c || !info || !c.img.naturalWidth) return;
    const ov = info.overlay || {};
    const w = ov.width || c.img.naturalWidth, h = ov.height || c.img.naturalHeight;
    c.canvas.width = w; c.canvas.height = h;
    const ctx = c.canvas.getContext("2d");
    ctx.clearRect(0, 0, w, h);
    (ov.candidates || []).forEach((segs) => lines(ctx, segs, "rgba(80,140,255,0.55)", 1));
    lines(ctx, ov.target || [], "rgba(255,204,26,0.9)", 1.5);
    lines(ctx, ov.approach || [], "rgb(255,128,0)", 2);
    lines(ctx, ov.chosen || [], "rgb(40,255,40)", 4);
    ctx.font = "14px sans-serif";
    for (const k of ov.keyframes || []) {
      ctx.fillStyle = "rgb(255,51,204)"; ctx.beginPath(); ctx.arc(k.x, k.y, 6, 0, 2 * Math.PI); ctx.fill();
      ctx.fillStyle = "#fff"; ctx.fillText(k.label, k.x + 8, k.y - 8);
    }
    const inside = (ov.chosen || []).filter((s) => s.every((v, i) => v >= 0 && v <= (i % 2 ? h : w)));
    c.box.dataset.chosen = String(inside.length);
    c.box.dataset.keyframes = String((ov.keyframes || []).length);
  }

  function render(s) {
    state = s;
    const st = s.status || {};
    $("cell-state").textContent = "cell: " + st.state;
    $("banners").replaceChildren(...s.banners.map((b) => el("div", b.level, b.text)));
    renderStages(s);
    const running = !!(s.goal && s.goal.running);
    $("execute").disabled = running; $("plan").disabled = running;
    $("detail").textContent = s.goal ? (s.goal.running ? (s.goal.stage || "sending") + ": " + s.goal.detail +
      " (" + s.goal.elapsed.toFixed(1) + " s)" : "") : "";
    showResult(s.goal && s.goal.result);
    renderHistory(s);
    for (const [name, info] of Object.entries(s.cameras)) {
      const c = camera(name);
      if (info.seq > 0 && info.seq !== c.seq && !c.loading) {
        c.seq = info.seq; c.loading = true;
        c.img.src = withToken("api/camera/" + encodeURIComponent(name) + ".jpg?seq=" + info.seq);
      }
      draw(name);
    }
    document.body.dataset.version = String(s.version);
  }

  function connect() {
    const es = new EventSource(withToken("api/events"));
    es.onmessage = (ev) => render(JSON.parse(ev.data));
    es.onerror = () => { $("cell-state").textContent = "console disconnected: retrying…"; };
  }
  connect();
})();
