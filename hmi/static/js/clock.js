// The site clock as the page sees it. Snapshots carry `site_time` (site seconds: UNIX time, or
// simulated seconds under simulation), so countdowns and the diagram follow a simulated clock.
// Between snapshots the page extrapolates from the latest one at `rate` site seconds per local
// second, measured over at least RATE_WINDOW_S of snapshots: 1 for a real site, the simulator's
// `--speed` under `tla demo --speed X` (without it a fast demo's countdowns would tick at 1x
// and jump at every snapshot). Choices: a rate within 5 % of 1 is taken as 1 (network jitter);
// the estimate restarts when site time goes back or snapshots pause for more than
// RATE_RESET_S; the time shown never goes back by less than 1 s (a snapshot a little behind
// the extrapolation holds the clock instead), so countdowns do not flicker up.

const RATE_WINDOW_S = 2;
const RATE_RESET_S = 10;

export class SiteClock {
  constructor() {
    this.rate = 1;
    this._anchor = null; // the latest snapshot: {site, local}
    this._ref = null; // start of the rate window: {site, local}
    this._shown = null;
  }

  /** A snapshot stamped `siteTime` (s) has just arrived. */
  update(siteTime, localTime = Date.now() / 1000) {
    if (typeof siteTime !== "number" || !Number.isFinite(siteTime)) return;
    const ref = this._ref;
    if (ref === null || siteTime < ref.site || localTime - ref.local > RATE_RESET_S) {
      this._ref = { site: siteTime, local: localTime };
      if (ref !== null && siteTime < ref.site) this.rate = 1;
    } else if (localTime - ref.local >= RATE_WINDOW_S) {
      const r = (siteTime - ref.site) / (localTime - ref.local);
      this.rate = Math.abs(r - 1) < 0.05 ? 1 : Math.min(100, Math.max(0.05, r));
      this._ref = { site: siteTime, local: localTime };
    }
    if (this._shown !== null && siteTime < this._shown - 1) this._shown = null; // a new run
    this._anchor = { site: siteTime, local: localTime };
  }

  /** Site time now, s (local time until the first snapshot). */
  now(localTime = Date.now() / 1000) {
    if (this._anchor === null) return localTime;
    const t = this._anchor.site + this.rate * (localTime - this._anchor.local);
    this._shown = this._shown === null ? t : Math.max(this._shown, t);
    return this._shown;
  }
}

export const siteClock = new SiteClock();
