// <tla-friction road="corridor">: friction coefficient μ per cell along the road (bars,
// opacity = confidence), the default μ dashed, stop lines marked. Set `.data` to a site
// snapshot. Mirrors `data-cells`.

const BG = "#0d1117";
const TEXT = "#c9d1d9";
const MU_TOP = 1.2;

function muColour(mu) {
  return mu >= 0.7 ? "#40c4ff" : mu >= 0.4 ? "#ffb300" : "#ff3b30";
}

class TlaFriction extends HTMLElement {
  set data(view) {
    this._data = view;
    this.draw();
  }

  connectedCallback() {
    if (!this.canvas) {
      this.canvas = document.createElement("canvas");
      this.canvas.setAttribute("role", "img");
      this.canvas.setAttribute("aria-label", "friction along the road");
      this.appendChild(this.canvas);
      new ResizeObserver(() => this.draw()).observe(this);
    }
    this.draw();
  }

  draw() {
    if (!this.canvas) return;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(200, this.clientWidth);
    const h = Math.max(80, this.clientHeight);
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(h * dpr);
    this.canvas.style.width = `${w}px`;
    this.canvas.style.height = `${h}px`;
    const ctx = this.canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, w, h);
    ctx.font = "12px system-ui, sans-serif";
    const data = this._data;
    const roads = data?.map?.roads ?? [];
    const roadId = this.getAttribute("road") ?? roads[0]?.road_id;
    const road = roads.find((r) => r.road_id === roadId);
    const profile = (data?.map?.friction ?? []).find((f) => f.road_id === roadId);
    if (!road) {
      ctx.fillStyle = TEXT;
      ctx.fillText("Waiting for the map…", 12, 22);
      this.dataset.cells = "0";
      return;
    }
    const m = { l: 58, r: 14, t: 10, b: 22 };
    const pw = w - m.l - m.r;
    const ph = h - m.t - m.b;
    const L = road.length_m;
    const x = (s) => m.l + (s / L) * pw;
    const y = (mu) => m.t + ph - (Math.min(mu, MU_TOP) / MU_TOP) * ph;
    ctx.fillStyle = TEXT;
    ctx.textAlign = "right";
    for (const mu of [0, 0.5, 1.0]) ctx.fillText(`μ ${mu.toFixed(1)}`, m.l - 6, y(mu) + 4);
    const cells = profile?.cells ?? [];
    const defaultMu = profile?.default_mu ?? null;
    if (defaultMu !== null) {
      ctx.fillStyle = "#30363d";
      ctx.fillRect(m.l, y(defaultMu), pw, m.t + ph - y(defaultMu));
    }
    for (const c of cells) {
      const a = x(c.from_m);
      const b = x(Math.min(L, c.from_m + profile.cell_m));
      ctx.globalAlpha = 0.35 + 0.65 * c.confidence;
      ctx.fillStyle = muColour(c.mu);
      ctx.fillRect(a + 0.5, y(c.mu), Math.max(1, b - a - 1), m.t + ph - y(c.mu));
    }
    ctx.globalAlpha = 1.0;
    if (defaultMu !== null) {
      ctx.strokeStyle = "#8b949e";
      ctx.setLineDash([5, 4]);
      ctx.beginPath();
      ctx.moveTo(m.l, y(defaultMu));
      ctx.lineTo(m.l + pw, y(defaultMu));
      ctx.stroke();
      ctx.setLineDash([]);
    }
    ctx.fillStyle = TEXT;
    ctx.textAlign = "center";
    ctx.strokeStyle = "#ffffff";
    for (const sig of road.signals ?? []) {
      ctx.beginPath();
      ctx.moveTo(x(sig.s_m), m.t);
      ctx.lineTo(x(sig.s_m), m.t + ph);
      ctx.stroke();
      ctx.fillText(sig.signal_id, x(sig.s_m), h - 6);
    }
    ctx.textAlign = "left";
    ctx.fillText("0 m", m.l, h - 6);
    ctx.textAlign = "right";
    ctx.fillText(`${L} m`, m.l + pw, h - 6);
    this.dataset.cells = String(cells.length);
  }
}

customElements.define("tla-friction", TlaFriction);
