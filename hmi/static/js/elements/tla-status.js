// <tla-status status="live|stale|offline|connecting" detail="...">: connection and data
// freshness, always visible. Mirrors `data-status`.

const LABEL = { live: "LIVE", stale: "STALE", offline: "OFFLINE", connecting: "CONNECTING" };

class TlaStatus extends HTMLElement {
  static observedAttributes = ["status", "detail"];

  connectedCallback() {
    if (!this.firstChild) {
      this.innerHTML = '<span class="dot" aria-hidden="true"></span><b></b> <span class="detail"></span>';
      this.setAttribute("role", "status");
    }
    this.render();
  }

  attributeChangedCallback() {
    this.render();
  }

  render() {
    if (!this.firstChild) return;
    const status = this.getAttribute("status") ?? "connecting";
    this.dataset.status = status;
    this.querySelector("b").textContent = LABEL[status] ?? status.toUpperCase();
    this.querySelector(".detail").textContent = this.getAttribute("detail") ?? "";
  }
}

customElements.define("tla-status", TlaStatus);
