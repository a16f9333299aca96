// The appliance's main page: live view, rig, capture of A and B, the pair and its conics.
"use strict";

const state = { session: null, frames: { a: null, b: null }, pair: null };
const $ = (id) => document.getElementById(id);
const MAX_MATCHES_DRAWN = 3000;

function degrees(radians) { return (radians * 180) / Math.PI; }

function rotationAngleDeg(R) {
  const cosine = (R[0][0] + R[1][1] + R[2][2] - 1) / 2;
  return degrees(Math.acos(Math.min(1, Math.max(-1, cosine))));
}

function vectorText(t) {
  return t ? `(${t.map((x) => x.toFixed(3)).join(", ")})` : "–";
}

async function busy(button, work) {
  button.disabled = true;
  try {
    await work();
  } catch (error) {
    omni.say(error.message, true);
  } finally {
    button.disabled = false;
    updateComputeButton();
  }
}

// --- devices and session --------------------------------------------------------------------

async function refreshDevices() {
  try {
    const devices = await omni.api("GET", "/api/devices");
    const rig = devices.rig;
    $("device-status").textContent = devices.available
      ? `camera ${devices.camera_id} · rig ${rig ? rig.state : "?"}`
      : `devices unavailable: ${devices.error}`;
    if (rig && rig.position) {
      $("rig-position").textContent = Object.entries(rig.position)
        .map(([name, value]) => `${name} = ${value.toFixed(2)}`).join(", ");
    }
    return devices;
  } catch (error) {
    $("device-status").textContent = `service unreachable: ${error.message}`;
    return null;
  }
}

async function openSession(fresh) {
  const saved = sessionStorage.getItem("omnipolar-session");
  if (saved && !fresh) {
    try {
      state.session = await omni.api("GET", `/api/sessions/${saved}`);
    } catch (_) { state.session = null; }
  }
  if (!state.session) {
    const created = await omni.api("POST", "/api/sessions",
      { name: `page ${new Date().toISOString()}` });
    state.session = created;
    sessionStorage.setItem("omnipolar-session", created.id);
  }
  $("session-label").textContent = `session ${state.session.id.slice(0, 8)}`;
  state.frames = { a: null, b: null };
  for (const frame of state.session.frames || []) {
    if (frame.role === "A") showFrame("a", frame);
    if (frame.role === "B") showFrame("b", frame);
  }
  updateComputeButton();
}

// --- capture and the rig -------------------------------------------------------------------

function showFrame(which, frame) {
  state.frames[which] = frame;
  const image = $(`image-${which}`);
  image.src = `/api/frames/${frame.id}/image.png`;
  image.dataset.frameId = frame.id;
  const overlay = $(`overlay-${which}`);
  overlay.setAttribute("viewBox", `0 0 ${frame.width} ${frame.height}`);
  omni.clear(overlay);
  const where = frame.position
    ? Object.entries(frame.position).map(([k, v]) => `${k} ${v.toFixed(1)}`).join(", ") : "";
  $(`caption-${which}`).textContent = `${frame.id.slice(0, 8)} ${where}`;
}

function updateComputeButton() {
  $("compute").disabled = !(state.frames.a && state.frames.b);
}

async function capture(which) {
  const frame = await omni.api("POST", `/api/sessions/${state.session.id}/capture`,
    { role: which.toUpperCase() });
  showFrame(which, frame);
  omni.say(`captured ${which.toUpperCase()} (${frame.width}×${frame.height})`);
}

function axisValues() {
  const body = {};
  const rail = parseFloat($("rail-mm").value);
  const turn = parseFloat($("turntable-deg").value);
  if (Number.isFinite(rail)) body.rail_mm = rail;
  if (Number.isFinite(turn)) body.turntable_deg = turn;
  return body;
}

async function move() {
  omni.say("moving…");
  const rig = await omni.api("POST", "/api/rig/move", axisValues());
  omni.say(`rig ${rig.state}`);
  await refreshDevices();
}

// A rig without homing switches: it is at the values in the fields (empty fields: 0).
async function setPosition() {
  const rig = await omni.api("POST", "/api/rig/position", axisValues());
  omni.say(`rig ${rig.state}: position stated`);
  await refreshDevices();
}

// --- the pair ------------------------------------------------------------------------------

function followJob(job) {
  return new Promise((resolve, reject) => {
    const events = new EventSource(`/api/jobs/${job.id}/events`);
    const update = (data) => {
      $("job-progress").value = data.progress;
      $("job-stage").textContent = data.stage;
      if (data.state === "done") { events.close(); resolve(data); }
      if (data.state === "failed") { events.close(); reject(new Error(data.error)); }
    };
    events.addEventListener("progress", (event) => update(JSON.parse(event.data)));
    events.onerror = async () => {  // the stream ended or broke: ask once more
      events.close();
      try {
        const data = await omni.api("GET", `/api/jobs/${job.id}`);
        if (data.state === "done") resolve(data);
        else if (data.state === "failed") reject(new Error(data.error));
        else setTimeout(() => followJob(job).then(resolve, reject), 300);
      } catch (error) { reject(error); }
    };
  });
}

async function compute() {
  omni.say("computing the pair…");
  const created = await omni.api("POST", `/api/sessions/${state.session.id}/pairs`,
    { frame_a: state.frames.a.id, frame_b: state.frames.b.id });
  await followJob(created.job);
  const pair = await omni.api("GET", `/api/pairs/${created.pair.id}`);
  showPair(pair);
  omni.say(`pair done: ${pair.result.num_inliers} inliers of ${pair.result.matches} matches`);
}

function showPair(pair) {
  state.pair = pair;
  document.body.dataset.pairId = pair.id;
  const r = pair.result;
  $("est-rot").textContent = rotationAngleDeg(r.R).toFixed(3);
  $("est-t").textContent = vectorText(r.t);
  const rig = r.rig;
  if (rig) {
    $("rig-rot").textContent = rig.rotation_deg.toFixed(3);
    $("rig-t").textContent = vectorText(rig.t_unit);
    $("err-rot").textContent = rig.rotation_error_deg !== undefined
      ? rig.rotation_error_deg.toFixed(3) : "–";
    $("err-t").textContent = rig.translation_error_deg !== undefined
      ? rig.translation_error_deg.toFixed(3) : "–";
  } else {
    for (const id of ["rig-rot", "rig-t", "err-rot", "err-t"]) $(id).textContent = "n/a";
  }
  $("sigmas").textContent = `rotation ${fixed(r.sigma_rotation_deg, 3)}, ` +
    `translation ${fixed(r.sigma_translation_deg, 3)}`;
  $("match-count").textContent = `${r.num_inliers} inliers of ${r.matches}`;
  $("median-residual").textContent = `${fixed(r.median_residual_px, 3)} px`;
  $("timings").textContent = Object.entries(r.timings_ms || {})
    .map(([stage, ms]) => `${stage} ${ms.toFixed(0)} ms`).join(" · ");
  drawHistogram(r);
  for (const which of ["a", "b"]) omni.clear($(`overlay-${which}`));
  drawMatches();
  drawEpipoles("a", r.epipoles_a);
  drawEpipoles("b", r.epipoles_b);
}

function fixed(value, digits) {
  return value === null || value === undefined ? "–" : value.toFixed(digits);
}

function layer(which, name) {
  const overlay = $(`overlay-${which}`);
  let group = overlay.querySelector(`g.${name}`);
  if (!group) group = omni.svg("g", { class: name }, overlay);
  return group;
}

function drawMatches() {
  for (const which of ["a", "b"]) omni.clear(layer(which, "matches"));
  if (!state.pair || !$("show-matches").checked) return;
  const r = state.pair.result;
  const count = Math.min(r.u_a.length, MAX_MATCHES_DRAWN);
  for (let i = 0; i < count; i++) {
    const cls = r.inliers[i] ? "match inlier" : "match outlier";
    omni.svg("circle", { cx: r.u_a[i][0], cy: r.u_a[i][1], r: 4, class: cls },
      layer("a", "matches"));
    omni.svg("circle", { cx: r.u_b[i][0], cy: r.u_b[i][1], r: 4, class: cls },
      layer("b", "matches"));
  }
}

function drawEpipoles(which, epipoles) {
  const group = layer(which, "epipoles");
  omni.clear(group);
  (epipoles || []).forEach((e, k) => {
    if (!e || e[0] === null) return;
    const [u, v] = e;
    if (k === 0) omni.svg("circle", { cx: u, cy: v, r: 10, class: "epipole" }, group);
    else omni.svg("path", { d: `M${u},${v - 11}L${u + 10},${v + 7}L${u - 10},${v + 7}Z`,
      class: "epipole" }, group);
  });
  group.dataset.count = String((epipoles || []).filter((e) => e && e[0] !== null).length);
}

function drawHistogram(result) {
  const svg = $("histogram");
  omni.clear(svg);
  const values = result.residuals_px.filter((x, i) => result.inliers[i] && x !== null);
  const bins = 24;
  const top = Math.max(1e-9, ...values);
  const counts = new Array(bins).fill(0);
  for (const x of values) counts[Math.min(bins - 1, Math.floor((x / top) * bins))]++;
  const most = Math.max(1, ...counts);
  const width = 300 / bins;
  counts.forEach((c, k) => {
    const h = (c / most) * 95;
    omni.svg("rect", { x: 10 + k * width, y: 100 - h, width: width - 1, height: h,
      class: "bar" }, svg);
  });
  omni.svg("text", { x: 10, y: 115, class: "axis" }, svg).textContent = "0";
  omni.svg("text", { x: 250, y: 115, class: "axis" }, svg).textContent =
    `${top.toFixed(2)} px`;
  svg.dataset.count = String(values.length);
}

async function clickPoint(event) {
  if (!state.pair) { omni.say("compute a pair first", true); return; }
  const overlay = event.currentTarget;
  const source = overlay.dataset.image;
  const target = source === "a" ? "b" : "a";
  const frame = state.frames[source];
  const box = overlay.getBoundingClientRect();
  // Pixel centres are at integer (u, v): the left edge of pixel 0 is u = -0.5.
  const u = ((event.clientX - box.left) * frame.width) / box.width - 0.5;
  const v = ((event.clientY - box.top) * frame.height) / box.height - 0.5;
  try {
    const conic = await omni.api("GET",
      `/api/pairs/${state.pair.id}/conic?u=${u.toFixed(2)}&v=${v.toFixed(2)}&source=${source}`);
    const clicked = layer(source, "clicked");
    omni.clear(clicked);
    omni.svg("circle", { cx: u, cy: v, r: 7, class: "click" }, clicked);
    const group = layer(target, "conic");
    omni.clear(group);
    omni.clear(layer(source, "conic"));
    const path = omni.svg("path", { d: omni.pathOf(conic.arc), class: "conic",
      id: `conic-${target}` }, group);
    path.dataset.kind = conic.kind;
    path.dataset.points = String(conic.arc.filter((p) => p && p[0] !== null).length);
    path.dataset.source = `${u.toFixed(2)},${v.toFixed(2)}`;
    drawEpipoles(source, conic.epipoles_source);
    drawEpipoles(target, conic.epipoles_target);
    $("conic-info").textContent = `(${u.toFixed(1)}, ${v.toFixed(1)}) in ` +
      `${source.toUpperCase()} → ${conic.kind} in ${target.toUpperCase()}`;
  } catch (error) {
    omni.say(error.message, true);
  }
}

// --- start ---------------------------------------------------------------------------------

window.addEventListener("DOMContentLoaded", async () => {
  $("live").src = "/api/stream.mjpg";
  $("move").addEventListener("click", (e) => busy(e.currentTarget, move));
  $("home").addEventListener("click", (e) => busy(e.currentTarget, async () => {
    await omni.api("POST", "/api/rig/home"); await refreshDevices();
  }));
  $("zero").addEventListener("click", (e) => busy(e.currentTarget, setPosition));
  $("stop").addEventListener("click", () => omni.api("POST", "/api/rig/stop")
    .then(refreshDevices, (error) => omni.say(error.message, true)));
  $("capture-a").addEventListener("click", (e) => busy(e.currentTarget, () => capture("a")));
  $("capture-b").addEventListener("click", (e) => busy(e.currentTarget, () => capture("b")));
  $("compute").addEventListener("click", (e) => busy(e.currentTarget, compute));
  $("new-session").addEventListener("click", (e) => busy(e.currentTarget, async () => {
    await openSession(true);
    for (const which of ["a", "b"]) {
      $(`image-${which}`).removeAttribute("src");
      omni.clear($(`overlay-${which}`));
    }
    state.pair = null;
  }));
  $("show-matches").addEventListener("change", drawMatches);
  for (const which of ["a", "b"]) $(`overlay-${which}`).addEventListener("click", clickPoint);
  await refreshDevices();
  try { await openSession(false); } catch (error) { omni.say(error.message, true); }
  setInterval(refreshDevices, 3000);
  document.body.dataset.ready = "true";
});
