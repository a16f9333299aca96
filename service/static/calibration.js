// The calibration page: the pattern of Fig. 7 over the live image, the rim fit, the numbers
// an assembler acts on, and storing the calibration used by later pairs.
"use strict";

const $ = (id) => document.getElementById(id);
// ~10 updates a second (issue 6); the next request leaves only when the last has answered.
const REFRESH_MS = 100;
let latest = null;

function pixel(p, digits) {
  return p ? `(${p[0].toFixed(digits)}, ${p[1].toFixed(digits)}) px` : "–";
}

function triple(values, sigmas, unit) {
  return `(${values.map((x, k) => `${x.toFixed(3)} ± ${sigmas[k].toFixed(3)}`).join(", ")}) ${unit}`;
}

function alignmentText(alignment, note) {
  if (!alignment) return note || "–";
  const parts = [`camera offset ${triple(alignment.offset_mm, alignment.offset_sigma_mm, "mm")}`,
    `tilt ${triple(alignment.tilt_deg, alignment.tilt_sigma_deg, "°")}`,
    `rim rms ${alignment.rim_rms_px.toFixed(3)} px`];
  if (!alignment.usable) parts.push(`not usable: ${alignment.message}`);
  return parts.concat(alignment.advice).join(" · ");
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
  $("alignment").textContent = alignmentText(view.alignment, view.alignment_note);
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
