// <tla-vehicle-list>: the vehicles on the site: speed, advised speed, warning, reason,
// position, data age; each links to its driver view. Set `.data` to a site snapshot.

import { kmh, metres, reasonText } from "../format.js";

const ADVICE = { green: "speed up", red: "slow down", none: "keep speed" };
import { VEHICLE_COLOURS } from "./tla-time-space.js";

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

class TlaVehicleList extends HTMLElement {
  set data(view) {
    this._view = view;
    this.render();
  }

  render() {
    const vehicles = this._view?.vehicles ?? [];
    this.dataset.count = String(vehicles.length);
    if (vehicles.length === 0) {
      this.innerHTML = "<p>No vehicles on the site.</p>";
      return;
    }
    let k = 0;
    const rows = vehicles
      .map((v) => {
        const drawn = v.trajectory?.length || v.advised_path?.length;
        const colour = drawn ? VEHICLE_COLOURS[k++ % VEHICLE_COLOURS.length] : "transparent";
        const age = v.age_s === null ? "—" : `${v.age_s.toFixed(1)} s`;
        return (
          `<tr data-vehicle="${esc(v.vehicle_id)}" class="${v.stale ? "stale" : ""}">` +
          `<td><span class="swatch" style="background:${colour}"></span>` +
          `<a href="/vehicle/${encodeURIComponent(v.vehicle_id)}">${esc(v.vehicle_id)}</a></td>` +
          `<td class="num">${kmh(v.speed_mps)}</td><td class="num">${kmh(v.advised_speed_mps)}</td>` +
          `<td class="advice" title="${esc(reasonText(v.reason))}"><span class="chip ${esc(v.warning)}" ` +
          `data-warning="${esc(v.warning)}">${esc(v.reason === "ok" ? ADVICE[v.warning] : v.reason)}</span></td>` +
          `<td class="num">${metres(v.s_m)}</td>` +
          `<td class="num">${v.stale ? "<b>stale</b> " : ""}${age}</td></tr>`
        );
      })
      .join("");
    this.innerHTML =
      '<table class="vehicles"><thead><tr><th>vehicle</th><th class="num">km/h</th><th class="num">advised</th>' +
      "<th>advice</th><th class=\"num\">s</th><th class=\"num\">age</th></tr></thead>" +
      `<tbody>${rows}</tbody></table>`;
  }
}

customElements.define("tla-vehicle-list", TlaVehicleList);
