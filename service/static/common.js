// Shared by the pages: the API client (the bearer token from the URL's #token=...), SVG
// helpers. Pixels are (u, v), u = column, v = row, as in the API.
"use strict";

const omni = (() => {
  const fromHash = new URLSearchParams(location.hash.slice(1)).get("token");
  if (fromHash) {
    sessionStorage.setItem("omnipolar-token", fromHash);
    history.replaceState(null, "", location.pathname + location.search);
  }
  const token = sessionStorage.getItem("omnipolar-token");

  async function api(method, path, body) {
    const headers = {};
    if (token && method !== "GET") headers.Authorization = `Bearer ${token}`;
    const init = { method, headers };
    if (body !== undefined) {
      headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    const response = await fetch(path, init);
    const text = await response.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch (_) { data = { detail: text }; }
    if (!response.ok) {
      const detail = data && data.detail ? data.detail : response.statusText;
      throw new Error(`${response.status}: ${detail}`);
    }
    return data;
  }

  const SVG = "http://www.w3.org/2000/svg";
  function svg(tag, attributes, parent) {
    const element = document.createElementNS(SVG, tag);
    for (const [name, value] of Object.entries(attributes || {})) {
      element.setAttribute(name, value);
    }
    if (parent) parent.appendChild(element);
    return element;
  }

  // A polyline of [u, v] rows with null (or [null, null]) breaks -> an SVG path "d".
  function pathOf(points) {
    let d = "";
    let pen = false;
    for (const p of points || []) {
      if (!p || p[0] === null || p[1] === null) { pen = false; continue; }
      d += `${pen ? "L" : "M"}${p[0].toFixed(2)},${p[1].toFixed(2)}`;
      pen = true;
    }
    return d;
  }

  function clear(element) {
    while (element.firstChild) element.removeChild(element.firstChild);
  }

  function say(text, isError) {
    const box = document.getElementById("message");
    if (!box) return;
    box.textContent = text;
    box.classList.toggle("error", Boolean(isError));
  }

  return { api, svg, pathOf, clear, say, token };
})();
