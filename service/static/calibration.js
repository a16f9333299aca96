// The calibration page: the pattern of Fig. 7 over the live image, the rim fit, the numbers
// an assembler acts on, and storing the calibration used by later pairs.
"use strict";

const $ = (id) => document.getElementById(id);
// ~10 updates a second; the next request leaves only when the last has answered.
const REFRESH_MS = 100;
let latest = null;

function pixel(p, digits) {
  return p ? `(${p[0].toFixed(digits)}, ${p[1].toFixed(digits)}) px` : "–";
}

const COMPONENTS = ["offset x", "offset y", "offset z", "tilt x", "tilt y"];

// One component as "+0.786 ± 0.008", or "not determined" (its 2 sigma beyond its tolerance:
// no move is advised for it, so no number invites one).
function component(value, sigma, determined) {
  if (!determined) return "not determined";
  return `${value >= 0 ? "+" : ""}${value.toFixed(3)} ± ${sigma.toFixed(3)}`;
}

function line(parent, text, cls) {
  const div = document.createElement("div");
  div.textContent = text;
  if (cls) div.className = cls;
  parent.appendChild(div);
  return div;
}

// The same numbers and advice as `omnipolar align`: the estimate, the moves (only for what the
// frame determines), and why anything is missing.
function showAlignment(alignment, note) {
  const cell = $("alignment");
  omni.clear(cell);
  delete cell.dataset.aligned;
  if (!alignment) {
    line(cell, note || "–", "status");
    cell.dataset.state = "failed";
    return;
  }
  const d = alignment.determined;
  const offsets = [0, 1, 2].map((k) =>
    component(alignment.offset_mm[k], alignment.sigma_offset_mm[k], d[k]));
  const tilts = [0, 1].map((k) =>
    component(alignment.tilt_deg[k], alignment.sigma_tilt_deg[k], d[3 + k]));
  line(cell, `camera offset from F′ (x, y, z): ${offsets.join(", ")} mm`, "estimate");
  line(cell, `tilt (about x, y): ${tilts.join(", ")} °`, "estimate");
  const verdict = line(cell, alignment.aligned ? "ALIGNED" : "advice:", "verdict");
  verdict.style.fontWeight = "bold";
  for (const advice of alignment.advice) line(cell, `• ${advice}`, "advice");
  for (const why of alignment.notes) line(cell, `note: ${why}`, "status");
  const rms = `rim ${alignment.rim_rms_px.toFixed(2)} px, reflection ` +
    `${alignment.disc_rms_px.toFixed(2)} px, target ${alignment.target_rms_px.toFixed(2)} px`;
  line(cell, `${alignment.boards_found.length} boards, ${alignment.target_points} target ` +
    `points; rms ${rms}; ${(1000 * alignment.time_s).toFixed(0)} ms`, "status");
  cell.dataset.state = "ready";
  cell.dataset.aligned = String(alignment.aligned);
  cell.dataset.moves = String(alignment.advice.filter((a) => /^(move|tilt) the camera/.test(a))
    .length);
  const undetermined = COMPONENTS.filter((_, k) => !d[k]);
  cell.dataset.undetermined = undetermined.join(",");
}

function drawPattern(view) {
  const overlay = $("calib-overlay");
  const [width, height] = view.image_size_px;
  overlay.setAttribute("viewBox", `0 0 ${width} ${height}`);
  omni.clear(overlay);
  const pattern = view.pattern;
  const draw = (points, cls) => {
    const d = omni.pathOf(points);
    if (d) omni.svg("path", { d, class: `pattern ${cls}` }, overlay);
  };
  for (const circle of pattern.elevation_circles) draw(circle.points, "elevation");
  for (const line of pattern.azimuth_lines) draw(line.points, "azimuth");
  draw(pattern.rim, "rim-model");
  if (view.fitted_rim) {
    const [u, v] = view.fitted_rim.center;
    omni.svg("circle", { cx: u, cy: v, r: view.fitted_rim.radius, class: "pattern rim-fit" },
      overlay);
  }
  overlay.dataset.paths = String(overlay.querySelectorAll("path").length);
}

function showNumbers(view) {
  const model = view.model_rim;
  const fit = view.fitted_rim;
  $("model-centre").textContent = model ? pixel(model.center, 2) : "no rim in the model";
  $("model-radius").textContent = model ? `${model.radius.toFixed(2)} px` : "–";
  if (fit) {
    const sigma = fit.center_sigma;
    $("fit-centre").textContent = `${pixel(fit.center, 2)} ± (${sigma[0].toFixed(2)}, ` +
      `${sigma[1].toFixed(2)})`;
    $("fit-radius").textContent =
      `${fit.radius.toFixed(2)} ± ${fit.radius_sigma.toFixed(2)} px`;
  } else {
    $("fit-centre").textContent = "–";
    $("fit-radius").textContent = "–";
  }
  const offset = view.rim_offset;
  $("rim-offset").textContent = offset
    ? `centre (${offset.du_px.toFixed(2)}, ${offset.dv_px.toFixed(2)}) px ` +
      `= ${offset.px.toFixed(2)} px; radius ${offset.radius_px.toFixed(2)} px` : "–";
  showAlignment(view.alignment, view.alignment_note);
  $("fit-note").textContent = view.fit_note || "";
  $("use-rim-centre").disabled = !fit;
  $("calibration-label").textContent =
    `${view.calibration.camera_id} · ${view.calibration.source} · ${view.calibration.id.slice(0, 8)}`;
  document.body.dataset.calibrationId = view.calibration.id;
}

async function refresh() {
  try {
    const view = await omni.api("GET", "/api/calibration/live");
    const changed = !latest || latest.calibration.id !== view.calibration.id;
    latest = view;
    drawPattern(view);
    showNumbers(view);
    if (changed) $("model-json").value = JSON.stringify(view.calibration.camera, null, 2);
    document.body.dataset.ready = "true";
  } catch (error) {
    omni.say(error.message, true);
  }
}

// The body is the camera record itself (what omnipolar calibrate writes as camera.json).
async function store(record, source) {
  const query = new URLSearchParams({ camera_id: latest.calibration.camera_id, source });
  const saved = await omni.api("PUT", `/api/calibration?${query}`, record);
  omni.say(`stored calibration ${saved.id.slice(0, 8)}: later frames and pairs use it`);
  await refresh();
}

window.addEventListener("DOMContentLoaded", () => {
  $("calib-live").src = "/api/stream.mjpg";
  $("save-model").addEventListener("click", async () => {
    try {
      await store(JSON.parse($("model-json").value), "calibration page");
    } catch (error) { omni.say(error.message, true); }
  });
  $("use-rim-centre").addEventListener("click", async () => {
    if (!latest || !latest.fitted_rim) return;
    const record = JSON.parse(JSON.stringify(latest.calibration.camera));
    [record.K[0][2], record.K[1][2]] = latest.fitted_rim.center;
    try { await store(record, "rim fit (calibration page)"); } catch (error) {
      omni.say(error.message, true);
    }
  });
  const loop = async () => {
    try { await refresh(); } finally { setTimeout(loop, REFRESH_MS); }
  };
  loop();
});
