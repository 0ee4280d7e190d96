// <tla-lights>: the next lights ahead of a vehicle: id, distance, colour now and countdown
// (<tla-countdown>), and the green the advice aims for, counted from now on the site clock
// like the countdown ("this green", "next green", "green after next"; the contract's
// `green_index` counts from the advice's time, and "next green" beside a light that is green
// now would be ambiguous). Set `.lights` to the snapshot's `lights_ahead` list.

import { siteClock } from "../clock.js";
import { metres } from "../format.js";
import { greenOrdinal } from "../signal.js";
import "./tla-countdown.js";

const AIM = ["aim: this green", "aim: next green", "aim: green after next"];

function targetText(la) {
  if (la.stale) return "timing stale";
  if (!la.target) return "";
  const k = greenOrdinal(la.events, siteClock.now(), la.target.window[0]);
  if (k === null) return la.target.green_index === 1 ? AIM[1] : AIM[2];
  return AIM[k] ?? `aim: green no. ${k}`;
}

const ticking = new Set();
setInterval(() => ticking.forEach((el) => el.renderTargets()), 100);

class TlaLights extends HTMLElement {
  set lights(list) {
    this._lights = list ?? [];
    this.render();
  }

  get lights() {
    return this._lights ?? [];
  }

  connectedCallback() {
    ticking.add(this);
    this.render();
  }

  disconnectedCallback() {
    ticking.delete(this);
  }

  /** The aim lines only, on the site clock (the countdowns tick by themselves). */
  renderTargets() {
    this.querySelectorAll(".light").forEach((row, k) => {
      const la = this.lights[k];
      const el = row.querySelector(".light-target");
      const text = la ? targetText(la) : "";
      if (el.textContent !== text) el.textContent = text;
    });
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
    });
    this.renderTargets();
  }
}

customElements.define("tla-lights", TlaLights);
