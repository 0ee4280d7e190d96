// The site clock as the page sees it. Snapshots carry `site_time` (site seconds: UNIX time, or
// simulated seconds under simulation); offset = site time of the latest snapshot - local
// receive time, so countdowns keep ticking between snapshots and follow a simulated clock.

export class SiteClock {
  constructor() {
    this.offset = null;
  }

  /** A snapshot stamped `siteTime` (s) has just arrived. */
  update(siteTime) {
    if (typeof siteTime === "number" && Number.isFinite(siteTime)) {
      this.offset = siteTime - Date.now() / 1000;
    }
  }

  /** Site time now, s (local time until the first snapshot). */
  now() {
    return Date.now() / 1000 + (this.offset ?? 0);
  }
}

export const siteClock = new SiteClock();
