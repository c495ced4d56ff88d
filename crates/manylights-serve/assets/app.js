// The render gallery: plain JavaScript over the JSON API. Images and event streams are
// fetched with the API token (kept in localStorage), so no token ever goes in a URL.
"use strict";

const $ = (sel) => document.querySelector(sel);
const el = (tag, cls, text) => {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
};

let token = localStorage.getItem("manylights-token") || "";
const state = { scenes: [], jobs: [], picked: [], watching: new Map(), blobs: new Map() };

function headers(extra) {
  const h = Object.assign({}, extra || {});
  if (token) h["Authorization"] = "Bearer " + token;
  return h;
}

async function api(path, opts) {
  opts = opts || {};
  opts.headers = headers(opts.headers);
  const r = await fetch(path, opts);
  if (r.status === 401) { askToken(); throw new Error("an API token is needed"); }
  const type = r.headers.get("content-type") || "";
  const body = type.includes("json") ? await r.json() : null;
  if (!r.ok) throw new Error((body && body.error) || r.status + " " + r.statusText);
  return body;
}

/** A job's image as an object URL (fetched with the token). */
async function blobUrl(path, fresh) {
  if (!fresh && state.blobs.has(path)) return state.blobs.get(path);
  const r = await fetch(path, { headers: headers() });
  if (!r.ok) return null;
  const url = URL.createObjectURL(await r.blob());
  const old = state.blobs.get(path);
  if (old) URL.revokeObjectURL(old);
  state.blobs.set(path, url);
  return url;
}

function askToken() {
  const d = $("#token-dialog");
  if (!d.open) d.showModal();
}
$("#token-btn").onclick = askToken;
$("#token-form").onsubmit = () => {
  token = $("#token-input").value.trim();
  localStorage.setItem("manylights-token", token);
  refresh();
};

const fmtTime = (s) => s == null ? "" : s < 60 ? s.toFixed(1) + " s" : Math.floor(s / 60) + " min " + Math.round(s % 60) + " s";
const fmtBytes = (b) => b < 1 << 20 ? (b / 1024).toFixed(0) + " KiB" : (b / (1 << 20)).toFixed(1) + " MiB";
const preset = (req) => req.quality ? req.quality : req.time ? req.time + " s" : (req.integrator || "auto");

// --- upload ---
const drop = $("#drop");
["dragenter", "dragover"].forEach((e) => drop.addEventListener(e, (ev) => { ev.preventDefault(); drop.classList.add("over"); }));
["dragleave", "drop"].forEach((e) => drop.addEventListener(e, (ev) => { ev.preventDefault(); drop.classList.remove("over"); }));
drop.addEventListener("drop", (ev) => { $("#files").files = ev.dataTransfer.files; showPicked(); });
$("#files").addEventListener("change", showPicked);
function showPicked() {
  const f = $("#files").files;
  const msg = $("#upload-msg");
  msg.className = "msg";
  msg.textContent = f.length ? f.length + " file(s): " + Array.from(f).map((x) => x.name).join(", ") : "";
}

$("#upload-form").onsubmit = async (ev) => {
  ev.preventDefault();
  const files = $("#files").files;
  const msg = $("#upload-msg");
  if (!files.length) { msg.className = "msg bad"; msg.textContent = "Choose a scene first."; return; }
  const form = new FormData();
  for (const f of files) form.append("file", f, f.webkitRelativePath || f.name);
  const name = $("#scene-name").value.trim();
  if (name) form.append("name", name);
  $("#upload-btn").disabled = true;
  msg.className = "msg"; msg.textContent = "Uploading and loading the scene…";
  try {
    const s = await api("/api/scenes", { method: "POST", body: form });
    msg.className = "msg ok";
    msg.textContent = "Loaded " + s.name + " (" + s.info.triangles.toLocaleString() + " triangles, " + s.info.lights + " lights)" +
      (s.warnings.length ? "\n" + s.warnings.length + " warning(s): " + s.warnings.join("; ") : "");
    $("#files").value = ""; $("#scene-name").value = "";
    await refresh();
  } catch (e) {
    msg.className = "msg bad"; msg.textContent = e.message;
  } finally {
    $("#upload-btn").disabled = false;
  }
};

// --- scenes ---
function renderScenes() {
  const box = $("#scenes");
  box.replaceChildren();
  if (!state.scenes.length) { box.append(el("p", "empty", "No scenes yet: upload one above.")); return; }
  for (const s of state.scenes) {
    const node = $("#scene-tpl").content.firstElementChild.cloneNode(true);
    node.dataset.scene = s.id;
    node.querySelector(".scene-name").textContent = s.name;
    const i = s.info || {};
    node.querySelector(".scene-meta").textContent =
      s.file + " · " + (i.triangles || 0).toLocaleString() + " triangles · " + (i.lights || 0).toLocaleString() +
      " lights · " + (i.resolution || []).join("×") + " · " + fmtBytes(s.bytes);
    if (s.warnings && s.warnings.length) node.querySelector(".scene-warn").textContent = "⚠ " + s.warnings.join(" · ");
    node.querySelector(".render").onclick = async (ev) => {
      const q = node.querySelector(".quality").value;
      const body = { scene: s.id };
      if (q.startsWith("time:")) body.time = Number(q.slice(5)); else body.quality = q;
      const res = node.querySelector(".res").value.trim().replace("×", "x");
      if (res) body.resolution = res;
      ev.target.disabled = true;
      try {
        await api("/api/jobs", { method: "POST", headers: { "Content-Type": "application/json", "Idempotency-Key": crypto.randomUUID() }, body: JSON.stringify(body) });
        await refresh();
      } catch (e) { alert(e.message); } finally { ev.target.disabled = false; }
    };
    box.append(node);
  }
}

// --- jobs ---
function jobCard(j) {
  const card = el("div", "card");
  card.dataset.job = j.id;
  if (state.picked.includes(j.id)) card.classList.add("picked");
  const thumb = el("div", "thumb");
  thumb.append(el("span", "", j.state === "done" ? "" : j.state === "running" ? "rendering…" : j.state));
  thumb.onclick = () => openViewer(j);
  const body = el("div", "body");
  const title = el("div", "title");
  title.append(el("span", "", j.scene_name || j.scene), el("span", "badge " + j.state, j.state));
  const req = j.request || {};
  const res = j.result && j.result.resolution ? j.result.resolution.join("×") : (req.resolution || "");
  const meta = el("div", "meta", [preset(req), res, j.result && j.result.seconds ? fmtTime(j.result.seconds) : ""].filter(Boolean).join(" · "));
  body.append(title, meta);
  if (j.state === "running" || j.state === "queued") {
    const bar = el("div", "progress"); const fill = el("div"); bar.append(fill);
    fill.style.width = (100 * (j.progress || 0)).toFixed(1) + "%";
    const eta = el("div", "meta eta", j.state === "queued" ? "waiting" : etaText(j));
    body.append(bar, eta);
  }
  if (j.error) body.append(el("div", "error", j.error));
  const actions = el("div", "actions");
  if (j.state === "done") {
    const pick = el("button", "", state.picked.includes(j.id) ? "Picked" : "Pick");
    pick.onclick = () => togglePick(j.id);
    actions.append(pick);
  }
  if (j.state === "running" || j.state === "queued") {
    const c = el("button", "danger", "Cancel");
    c.onclick = async () => { try { await api("/api/jobs/" + j.id + "/cancel", { method: "POST" }); } catch (e) { alert(e.message); } refresh(); };
    actions.append(c);
  } else {
    const rr = el("button", "", "Re-render");
    rr.onclick = () => rerender(j);
    actions.append(rr);
  }
  body.append(actions);
  card.append(thumb, body);
  if (j.state === "done") {
    blobUrl("/api/jobs/" + j.id + "/thumb.png").then((u) => { if (u) { const im = el("img"); im.src = u; im.alt = j.scene_name || ""; thumb.replaceChildren(im); } });
  } else if (j.state === "running" && j.previews > 0) {
    showPreview(j.id, thumb);
  }
  return card;
}

function etaText(j) {
  const p = Math.round(100 * (j.progress || 0)) + "%";
  return j.eta != null ? p + " · " + fmtTime(j.eta) + " left" : p;
}

async function showPreview(id, thumb) {
  const u = await blobUrl("/api/jobs/" + id + "/preview.png", true);
  if (u) { const im = el("img"); im.src = u; thumb.replaceChildren(im); }
}

function renderJobs() {
  const box = $("#jobs");
  box.replaceChildren();
  if (!state.jobs.length) { box.append(el("p", "empty", "No renders yet.")); return; }
  for (const j of state.jobs) box.append(jobCard(j));
  $("#compare-btn").disabled = state.picked.length !== 2;
}

function togglePick(id) {
  const i = state.picked.indexOf(id);
  if (i >= 0) state.picked.splice(i, 1); else { state.picked.push(id); if (state.picked.length > 2) state.picked.shift(); }
  renderJobs();
}

async function rerender(j) {
  const q = prompt("Re-render at which quality? (preview, draft, good, final, or seconds)", (j.request && j.request.quality) || "good");
  if (!q) return;
  const body = /^[0-9.]+$/.test(q.trim()) ? { time: Number(q) } : { quality: q.trim() };
  const res = prompt("Resolution (WxH, empty: the same)", (j.request && j.request.resolution) || "");
  if (res) body.resolution = res.trim();
  try {
    await api("/api/jobs/" + j.id + "/rerender", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  } catch (e) { alert(e.message); }
  refresh();
}

/** Follows a running job's Server-Sent Events (read with fetch, which can send the token). */
async function watch(id) {
  if (state.watching.has(id)) return;
  const ctl = new AbortController();
  state.watching.set(id, ctl);
  try {
    const r = await fetch("/api/jobs/" + id + "/events", { headers: headers(), signal: ctl.signal });
    const reader = r.body.getReader();
    const dec = new TextDecoder();
    let buf = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buf += dec.decode(value, { stream: true });
      let k;
      while ((k = buf.indexOf("\n\n")) >= 0) {
        const chunk = buf.slice(0, k); buf = buf.slice(k + 2);
        let ev = "message", data = "";
        for (const line of chunk.split("\n")) {
          if (line.startsWith("event:")) ev = line.slice(6).trim();
          else if (line.startsWith("data:")) data += line.slice(5).trim();
        }
        if (data) onEvent(id, ev, JSON.parse(data));
      }
    }
  } catch (e) { /* closed */ }
  state.watching.delete(id);
}

function onEvent(id, ev, data) {
  const card = document.querySelector('.card[data-job="' + id + '"]');
  if (ev === "progress" && card) {
    const fill = card.querySelector(".progress > div");
    if (fill) fill.style.width = (100 * data.progress).toFixed(1) + "%";
    const eta = card.querySelector(".eta");
    if (eta) eta.textContent = etaText(data);
    const badge = card.querySelector(".badge");
    if (badge && badge.textContent === "queued") { badge.textContent = "running"; badge.className = "badge running"; }
  } else if (ev === "preview" && card) {
    showPreview(id, card.querySelector(".thumb"));
  } else if (ev === "state" && ["done", "failed", "cancelled"].includes(data.state)) {
    refresh();
  }
}

// --- viewer and comparison ---
function info(pairs) {
  const dl = el("dl");
  for (const [k, v] of pairs) if (v !== undefined && v !== null && v !== "") dl.append(el("dt", "", k), el("dd", "", String(v)));
  return dl;
}

async function openViewer(j) {
  const d = $("#viewer");
  $("#viewer-title").textContent = (j.scene_name || j.scene) + " — " + preset(j.request || {});
  const stage = $("#stage"); stage.replaceChildren(el("span", "empty", j.state === "done" ? "loading…" : "no image yet (" + j.state + ")"));
  const aside = $("#viewer-info"); aside.replaceChildren();
  const r = j.result || {};
  aside.append(info([
    ["state", j.state], ["integrator", r.integrator], ["resolution", r.resolution && r.resolution.join("×")],
    ["samples", r.spp], ["passes", r.passes], ["render time", fmtTime(r.seconds)],
    ["predicted relMSE", r.predicted_rel_mse != null ? r.predicted_rel_mse.toExponential(2) : ""],
    ["job", j.id], ["error", j.error],
  ]));
  if (r.notes && r.notes.length) aside.append(el("p", "meta", r.notes.join(" ")));
  const actions = el("div", "actions");
  if (j.state === "done") {
    for (const [label, file] of [["PNG", "image.png"], ["EXR", "image.exr"]]) {
      const b = el("button", "", "Download " + label);
      b.onclick = async () => {
        const u = await blobUrl("/api/jobs/" + j.id + "/" + file);
        const a = el("a"); a.href = u; a.download = "manylights-" + j.id + "." + file.split(".")[1]; a.click();
      };
      actions.append(b);
    }
  }
  const rr = el("button", "", "Re-render"); rr.onclick = () => { d.close(); rerender(j); };
  actions.append(rr);
  aside.append(actions);
  d.showModal();
  if (j.state === "done") {
    const u = await blobUrl("/api/jobs/" + j.id + "/image.png");
    const im = el("img"); im.src = u; im.alt = "render"; stage.replaceChildren(im);
  }
}
$("#viewer-close").onclick = () => $("#viewer").close();

$("#compare-btn").onclick = async () => {
  const [a, b] = state.picked.map((id) => state.jobs.find((j) => j.id === id));
  if (!a || !b) return;
  const [ua, ub] = await Promise.all([blobUrl("/api/jobs/" + a.id + "/image.png"), blobUrl("/api/jobs/" + b.id + "/image.png")]);
  $("#viewer-title").textContent = "Compare";
  const wrap = el("div", "compare");
  const base = el("img"); base.src = ub; base.alt = "right";
  const top = el("div", "top"); const ti = el("img"); ti.src = ua; ti.alt = "left"; top.append(ti);
  const handle = el("div", "handle");
  wrap.append(base, top, handle, el("span", "label l", preset(a.request)), el("span", "label r", preset(b.request)));
  $("#stage").replaceChildren(wrap);
  const slider = el("input"); slider.type = "range"; slider.min = 0; slider.max = 1000; slider.value = 500; slider.setAttribute("aria-label", "Split");
  const set = (f) => {
    const w = base.clientWidth;
    top.style.width = (f * w) + "px"; ti.style.width = w + "px"; ti.style.height = base.clientHeight + "px";
    handle.style.left = (f * w) + "px";
  };
  slider.oninput = () => set(slider.value / 1000);
  base.onload = () => set(slider.value / 1000);
  let drag = false;
  wrap.onpointerdown = (e) => { drag = true; wrap.setPointerCapture(e.pointerId); move(e); };
  wrap.onpointermove = (e) => drag && move(e);
  wrap.onpointerup = () => { drag = false; };
  function move(e) { const r = base.getBoundingClientRect(); const f = Math.min(1, Math.max(0, (e.clientX - r.left) / r.width)); slider.value = f * 1000; set(f); }
  const aside = $("#viewer-info"); aside.replaceChildren(
    info([["left", (a.scene_name || "") + " · " + preset(a.request) + " · " + fmtTime(a.result.seconds)],
          ["right", (b.scene_name || "") + " · " + preset(b.request) + " · " + fmtTime(b.result.seconds)]]),
    slider);
  $("#viewer").showModal();
};

// --- refresh ---
async function refresh() {
  try {
    const me = await api("/api/me");
    $("#who").textContent = me.open ? "local" : "signed in as " + me.name;
    const [s, j] = await Promise.all([api("/api/scenes"), api("/api/jobs")]);
    state.scenes = s.scenes; state.jobs = j.jobs;
    state.picked = state.picked.filter((id) => state.jobs.some((x) => x.id === id && x.state === "done"));
    renderScenes(); renderJobs();
    for (const job of state.jobs) if (job.state === "running" || job.state === "queued") watch(job.id);
  } catch (e) {
    $("#who").textContent = e.message;
  }
}

refresh();
setInterval(() => { if (state.jobs.some((j) => j.state === "queued" || j.state === "running")) refresh(); }, 5000);
