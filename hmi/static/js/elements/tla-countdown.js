// <tla-countdown events='[MovementEvent, ...]'>: the colour of a light now and a countdown
// to its next switch, computed in the page from the events' ends and the site clock offset
// (clock.js), ticking every 100 ms. Mirrors `data-state` and `data-remaining` (s, 0.1 s).

import { siteClock } from "../clock.js";
import { colourName, countdown } from "../format.js";
import { nextSwitch, stateAfter } from "../signal.js";

const ticking = new Set();
setInterval(() => ticking.forEach((el) => el.render()), 100);

class TlaCountdown extends HTMLElement {
  static observedAttributes = ["events"];

  connectedCallback() {
    if (!this.firstChild) {
      this.innerHTML =
        '<span class="lamp" aria-hidden="true"></span><span class="cd-state"></span>' +
        '<span class="cd-time"></span><span class="cd-next"></span>';
    }
    ticking.add(this);
    this.render();
  }

  disconnectedCallback() {
    ticking.delete(this);
  }

  attributeChangedCallback() {
    try {
      this._events = JSON.parse(this.getAttribute("events") ?? "[]");
    } catch (err) {
      this._events = [];
    }
    this.render();
  }

  render() {
    if (!this.firstChild) return;
    const t = siteClock.now();
    const { state, at } = nextSwitch(this._events ?? [], t);
    const remaining = at === null ? null : Math.max(0, at - t);
    const next = stateAfter(this._events ?? [], t);
    this.dataset.state = state ?? "unknown";
    this.dataset.remaining = remaining === null ? "" : remaining.toFixed(1);
    this.querySelector(".lamp").className = `lamp ${colourName(state)}`;
    this.querySelector(".cd-state").textContent = state === null ? "no data" : state.toUpperCase();
    this.querySelector(".cd-time").textContent = countdown(remaining);
    this.querySelector(".cd-next").textContent = next ? `then ${next}` : "";
  }
}

customElements.define("tla-countdown", TlaCountdown);
