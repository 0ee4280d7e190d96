// Operator view /: vehicles, the corridor's time–space diagram, friction along the road and
// active-map health. Data: /ws/site (SiteView).

import { siteClock } from "./clock.js";
import { clockTime } from "./format.js";
import { LiveSocket } from "./socket.js";
import "./elements/tla-friction.js";
import "./elements/tla-health.js";
import "./elements/tla-status.js";
import "./elements/tla-time-space.js";
import "./elements/tla-vehicle-list.js";

const $ = (sel) => document.querySelector(sel);
const socket = new LiveSocket("/ws/site");
const status = $("tla-status");
let view = null;

socket.addEventListener("snapshot", (ev) => {
  view = ev.detail;
  siteClock.update(view.site_time);
  $("#site").textContent = view.site;
  $("tla-time-space").data = view;
  $("tla-friction").data = view;
  $("tla-vehicle-list").data = view;
  $("tla-health").data = view.health;
  const road = view.map.roads[0];
  $("#road").textContent = road ? `${road.road_id}, ${road.length_m} m, ${road.signals.length} lights` : "no road yet";
});

function tick() {
  $("#clock").textContent = view ? clockTime(siteClock.now()) : "—";
  status.setAttribute("status", socket.status);
  const silence = socket.silence();
  const retry = socket.retryIn();
  status.setAttribute(
    "detail",
    socket.status === "stale"
      ? `no update for ${silence?.toFixed(0)} s`
      : socket.status === "offline"
        ? `reconnecting in ${(retry ?? 0).toFixed(0)} s`
        : "",
  );
  document.body.dataset.stale = String(socket.status !== "live");
}

socket.addEventListener("status", tick);
socket.addEventListener("tick", tick);
window.tlaSocket = socket;
socket.start();
tick();
