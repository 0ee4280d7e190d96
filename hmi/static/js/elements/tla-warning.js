// <tla-warning warning="green|red|none" reason="ok" stale>: the driver's one big warning.
// green = speed up, red = slow down, none = keep speed (reason ok) or no advice (other reasons).
// The element mirrors its state on `data-warning` (and `data-stale`, `data-reason`).

import { reasonText } from "../format.js";

const TEXT = {
  green: { icon: "▲", title: "SPEED UP", sub: "to catch the green" },
  red: { icon: "▼", title: "SLOW DOWN", sub: "to arrive on green" },
};

class TlaWarning extends HTMLElement {
  static observedAttributes = ["warning", "reason", "stale"];

  connectedCallback() {
    if (!this.firstChild) {
      this.innerHTML =
        '<div class="warning-icon" aria-hidden="true"></div>' +
        '<div class="warning-title"></div><div class="warning-sub"></div>';
      this.setAttribute("role", "status");
      this.setAttribute("aria-live", "assertive");
    }
    this.render();
  }

  attributeChangedCallback() {
    this.render();
  }

  render() {
    if (!this.firstChild) return;
    const stale = this.hasAttribute("stale");
    const raw = this.getAttribute("warning");
    const warning = !stale && (raw === "green" || raw === "red") ? raw : "none";
    const reason = this.getAttribute("reason") ?? "no-advisory";
    this.dataset.warning = warning;
    this.dataset.stale = String(stale);
    this.dataset.reason = reason;
    let icon, title, sub;
    if (warning !== "none") {
      ({ icon, title, sub } = TEXT[warning]);
    } else if (!stale && reason === "ok") {
      [icon, title, sub] = ["●", "KEEP SPEED", "no change needed"];
    } else {
      [icon, title, sub] = ["–", "NO ADVICE", reasonText(reason)];
    }
    this.dataset.kind = warning !== "none" ? warning : reason === "ok" && !stale ? "keep" : "no-advice";
    this.querySelector(".warning-icon").textContent = icon;
    this.querySelector(".warning-title").textContent = title;
    this.querySelector(".warning-sub").textContent = sub;
  }
}

customElements.define("tla-warning", TlaWarning);
