// <tla-lights>: the next lights ahead of a vehicle: id, distance, colour now and countdown
// (<tla-countdown>), and the green the advice aims for. Set `.lights` to the snapshot's
// `lights_ahead` list.

import { metres } from "../format.js";
import "./tla-countdown.js";

class TlaLights extends HTMLElement {
  set lights(list) {
    this._lights = list ?? [];
    this.render();
  }

  get lights() {
    return this._lights ?? [];
  }

  connectedCallback() {
    this.render();
  }

  render() {
    const lights = this.lights;
    if (lights.length === 0) {
      this.innerHTML = '<p class="no-lights">No lights ahead</p>';
      return;
    }
    // Reuse rows so countdowns keep ticking without flicker.
    if (this.querySelectorAll(".light").length !== lights.length || this.querySelector(".no-lights")) {
      this.innerHTML = lights
        .map(
          () =>
            '<div class="light"><div class="light-id"></div><div class="light-dist"></div>' +
            '<tla-countdown></tla-countdown><div class="light-target"></div></div>',
        )
        .join("");
    }
    this.querySelectorAll(".light").forEach((row, k) => {
      const la = lights[k];
      row.dataset.signal = la.signal_id;
      row.dataset.stale = String(la.stale);
      row.querySelector(".light-id").textContent = la.signal_id;
      row.querySelector(".light-dist").textContent = metres(la.distance_m);
      const events = JSON.stringify(la.stale && !la.known ? [] : la.events);
      const cd = row.querySelector("tla-countdown");
      if (cd.getAttribute("events") !== events) cd.setAttribute("events", events);
      const target = la.target
        ? `aim: ${la.target.green_index === 1 ? "next green" : "green after next"}`
        : "";
      row.querySelector(".light-target").textContent = la.stale ? "timing stale" : target;
    });
  }
}

customElements.define("tla-lights", TlaLights);
