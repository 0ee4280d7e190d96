// Driver view /vehicle/{id}: one big warning, current and advised speed, the next lights
// with countdowns, and a plain stale/offline banner. Data: /ws/vehicle/{id} (VehiclePage).

import { siteClock } from "./clock.js";
import { kmh, reasonText } from "./format.js";
import { LiveSocket } from "./socket.js";
import "./elements/tla-lights.js";
import "./elements/tla-status.js";
import "./elements/tla-warning.js";

const vehicleId = decodeURIComponent(location.pathname.replace(/\/+$/, "").split("/").pop());
document.title = `${vehicleId} · tla-edge`;
document.querySelector("#vehicle-id").textContent = vehicleId;

const $ = (sel) => document.querySelector(sel);
const warning = $("tla-warning");
const status = $("tla-status");
const lights = $("tla-lights");
const banner = $("#stale-banner");
const socket = new LiveSocket(`/ws/vehicle/${encodeURIComponent(vehicleId)}`);
let page = null;
let receivedAt = 0;

function render() {
  const silence = socket.silence();
  const v = page?.vehicle ?? null;
  const staleAfter = page?.stale_after_s ?? 2;
  const age = v?.age_s == null ? null : v.age_s + (performance.now() - receivedAt) / 1000;
  let stale = null; // why the data shown cannot be trusted
  if (socket.status === "offline" || socket.status === "connecting") stale = "connection-lost";
  else if (socket.status === "stale") stale = "connection-lost";
  else if (!v) stale = "no-vehicle";
  else if (age === null || age > staleAfter) stale = "stale-data";

  document.body.dataset.stale = String(stale !== null);
  if (stale) {
    warning.setAttribute("stale", "");
    warning.setAttribute("reason", stale);
  } else {
    warning.removeAttribute("stale");
    warning.setAttribute("reason", v.reason);
  }
  warning.setAttribute("warning", v && !stale ? v.warning : "none");

  $("#speed").textContent = kmh(v?.speed_mps);
  // An advised speed only goes with advice: not when stale or when there is none.
  $("#advised").textContent = stale || v.reason !== "ok" ? "—" : kmh(v.advised_speed_mps);
  const mode = v?.mode ? v.mode.toUpperCase() : "";
  $("#mode").textContent = mode;
  // The green a light is aimed at is part of the advice: not shown without it.
  const advice = !stale && v.reason === "ok";
  lights.lights = (v?.lights_ahead ?? []).map((la) => (advice ? la : { ...la, target: null }));

  let detail = "";
  if (socket.status === "live") detail = "";
  else if (socket.status === "stale") detail = `no update for ${silence?.toFixed(0)} s`;
  else {
    const retry = socket.retryIn();
    detail = retry === null ? "connecting…" : `reconnecting in ${retry.toFixed(0)} s`;
  }
  status.setAttribute("status", socket.status);
  status.setAttribute("detail", detail);

  if (stale) {
    banner.hidden = false;
    const ageText = age === null ? "" : ` — last vehicle data ${age.toFixed(0)} s ago`;
    banner.textContent =
      stale === "connection-lost"
        ? `NO CONNECTION — ${detail || "reconnecting"}`
        : `${reasonText(stale).toUpperCase()}${stale === "stale-data" ? ageText : ""}`;
  } else {
    banner.hidden = true;
  }
  const staleSignals = page?.signals_stale ?? [];
  $("#signals-note").textContent = staleSignals.length ? `Stale signal data: ${staleSignals.join(", ")}` : "";
}

socket.addEventListener("snapshot", (ev) => {
  page = ev.detail;
  receivedAt = performance.now();
  siteClock.update(page.site_time);
  render();
});
socket.addEventListener("status", render);
socket.addEventListener("tick", render);
window.tlaSocket = socket; // for tests and the curious
socket.start();
render();
