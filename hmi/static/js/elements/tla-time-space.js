// <tla-time-space road="corridor" past="120" future="60">: the corridor's time–space diagram.
// x: site time around now (past s back, future s ahead), y: abscissa s along the road (m).
// Signal phases are green/amber/red bars at each stop line over time; each vehicle's (t, s)
// trajectory is a solid line, its advised path ahead (NMPC profile or v_ref) a dashed one.
// Set `.data` to a site snapshot (`SiteView`); redraws ~10 times a second on the site clock.
// Mirrors `data-frames` (frames drawn), `data-signals`, `data-vehicles`, `data-road`.

import { siteClock } from "../clock.js";

export const PHASE_COLOURS = {
  green: "#1ed760",
  yellow: "#ffb300",
  red: "#ff3b30",
  dark: "#555555",
  unknown: "#555555",
};
export const VEHICLE_COLOURS = ["#40c4ff", "#ffd740", "#e040fb", "#ff6e40", "#b2ff59", "#ff80ab"];
const BG = "#0d1117";
const GRID = "#2b3440";
const TEXT = "#c9d1d9";

class TlaTimeSpace extends HTMLElement {
  static observedAttributes = ["road", "past", "future"];

  constructor() {
    super();
    this._data = null;
    this._frames = 0;
    this._lastDraw = 0;
  }

  set data(view) {
    this._data = view;
  }

  connectedCallback() {
    if (!this.canvas) {
      this.canvas = document.createElement("canvas");
      this.canvas.setAttribute("role", "img");
      this.canvas.setAttribute("aria-label", "time–space diagram of the corridor");
      this.appendChild(this.canvas);
    }
    this._running = true;
    const loop = (ts) => {
      if (!this._running) return;
      if (ts - this._lastDraw > 95) {
        this._lastDraw = ts;
        this.draw();
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  disconnectedCallback() {
    this._running = false;
  }

  _size() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(200, this.clientWidth);
    const h = Math.max(160, this.clientHeight);
    if (this.canvas.width !== Math.round(w * dpr) || this.canvas.height !== Math.round(h * dpr)) {
      this.canvas.width = Math.round(w * dpr);
      this.canvas.height = Math.round(h * dpr);
      this.canvas.style.width = `${w}px`;
      this.canvas.style.height = `${h}px`;
    }
    const ctx = this.canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx, w, h };
  }

  draw() {
    const { ctx, w, h } = this._size();
    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, w, h);
    ctx.font = "12px system-ui, sans-serif";
    const data = this._data;
    const roads = data?.map?.roads ?? [];
    const roadId = this.getAttribute("road") ?? roads[0]?.road_id;
    const road = roads.find((r) => r.road_id === roadId);
    if (!road) {
      ctx.fillStyle = TEXT;
      ctx.fillText("Waiting for the map…", 20, 30);
      this.dataset.frames = String(++this._frames);
      this.dataset.signals = "0";
      this.dataset.vehicles = "0";
      return;
    }
    const past = Number(this.getAttribute("past") ?? 120);
    const future = Number(this.getAttribute("future") ?? 60);
    const now = siteClock.now();
    const t0 = now - past;
    const t1 = now + future;
    const m = { l: 58, r: 26, t: 14, b: 34 };
    const pw = w - m.l - m.r;
    const ph = h - m.t - m.b;
    const L = road.length_m;
    const x = (t) => m.l + ((t - t0) / (t1 - t0)) * pw;
    const y = (s) => m.t + ph - (s / L) * ph;

    // Grid and axes.
    ctx.strokeStyle = GRID;
    ctx.lineWidth = 1;
    ctx.fillStyle = TEXT;
    ctx.textAlign = "center";
    for (let k = Math.ceil(-past / 30); k * 30 <= future; k++) {
      const xx = x(now + k * 30);
      ctx.beginPath();
      ctx.moveTo(xx, m.t);
      ctx.lineTo(xx, m.t + ph);
      ctx.stroke();
      ctx.fillText(k === 0 ? "now" : `${k > 0 ? "+" : "−"}${Math.abs(k * 30)} s`, xx, h - m.b + 16);
    }
    const step = L > 3000 ? 500 : L > 1200 ? 250 : 100;
    ctx.textAlign = "right";
    for (let s = 0; s <= L + 1e-6; s += step) {
      ctx.beginPath();
      ctx.moveTo(m.l, y(s));
      ctx.lineTo(m.l + pw, y(s));
      ctx.stroke();
      ctx.fillText(`${s} m`, m.l - 6, y(s) + 4);
    }
    ctx.textAlign = "left";
    ctx.fillText("time (site clock)", m.l + pw - 100, h - 4);

    // Signal phases at each stop line.
    ctx.save();
    ctx.beginPath();
    ctx.rect(m.l, m.t - 8, pw, ph + 16);
    ctx.clip();
    const signals = (data.map.signals ?? []).filter((s) => s.road_id === road.road_id);
    for (const sig of signals) {
      const yy = y(sig.s_m);
      ctx.globalAlpha = sig.stale ? 0.35 : 1.0;
      const phases = sig.timeline?.length ? sig.timeline : [];
      for (const p of phases) {
        const a = Math.max(p.start, t0);
        const b = Math.min(p.end ?? t1, t1);
        if (b <= a) continue;
        ctx.fillStyle = PHASE_COLOURS[p.state] ?? PHASE_COLOURS.unknown;
        ctx.fillRect(x(a), yy - 5, x(b) - x(a), 10);
      }
      ctx.globalAlpha = 1.0;
    }
    ctx.restore();
    ctx.fillStyle = TEXT;
    ctx.textAlign = "left";
    for (const sig of signals) {
      ctx.fillText(sig.stale ? `${sig.signal_id} (stale)` : sig.signal_id, m.l + 4, y(sig.s_m) - 8);
    }

    // Vehicles: trajectory, advised path, position.
    ctx.save();
    ctx.beginPath();
    ctx.rect(m.l, m.t, pw, ph);
    ctx.clip();
    const vehicles = (data.vehicles ?? []).filter((v) => v.trajectory?.length || v.advised_path?.length);
    vehicles.forEach((v, k) => {
      const colour = VEHICLE_COLOURS[k % VEHICLE_COLOURS.length];
      ctx.strokeStyle = colour;
      ctx.lineWidth = 2.5;
      ctx.setLineDash([]);
      ctx.beginPath();
      let prev = null;
      for (const [t, s] of v.trajectory ?? []) {
        if (prev === null || t - prev > 3) ctx.moveTo(x(t), y(s));
        else ctx.lineTo(x(t), y(s));
        prev = t;
      }
      ctx.stroke();
      if (v.advised_path?.length > 1) {
        ctx.setLineDash([7, 5]);
        ctx.lineWidth = 2;
        ctx.beginPath();
        v.advised_path.forEach(([t, s], i) => (i ? ctx.lineTo(x(t), y(s)) : ctx.moveTo(x(t), y(s))));
        ctx.stroke();
        ctx.setLineDash([]);
      }
      const last = v.trajectory?.[v.trajectory.length - 1] ?? v.advised_path?.[0];
      if (last) {
        ctx.fillStyle = colour;
        ctx.beginPath();
        ctx.arc(x(last[0]), y(last[1]), 5, 0, 2 * Math.PI);
        ctx.fill();
        ctx.fillText(v.vehicle_id, x(last[0]) + 8, y(last[1]) - 6);
      }
    });
    ctx.restore();

    // Now.
    ctx.strokeStyle = "#ffffff";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x(now), m.t);
    ctx.lineTo(x(now), m.t + ph);
    ctx.stroke();

    this.dataset.frames = String(++this._frames);
    this.dataset.signals = String(signals.length);
    this.dataset.vehicles = String(vehicles.length);
    this.dataset.road = road.road_id;
  }
}

customElements.define("tla-time-space", TlaTimeSpace);
