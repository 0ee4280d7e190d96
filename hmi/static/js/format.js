// Formatting for the pages: km/h at the edges (SI inside), reasons in words.

export function kmh(mps) {
  return mps === null || mps === undefined ? "—" : String(Math.round(mps * 3.6));
}

export function metres(m) {
  if (m === null || m === undefined) return "—";
  return m >= 1000 ? `${(m / 1000).toFixed(2)} km` : `${Math.round(m)} m`;
}

const REASONS = {
  ok: "No change needed",
  inactive: "Not active: no light within range",
  "no-signal-data": "No signal data for the lights ahead",
  "stale-spat": "Signal timing is out of date",
  "no-feasible": "No feasible plan to catch a green",
  "off-road": "Off the mapped road",
  "solver-failed": "Optimiser failed",
  deadline: "Advice came too late",
  "no-advisory": "No advisory received yet",
  "stale-advice": "Advice is out of date",
  "stale-data": "Data is out of date",
  "connection-lost": "Connection to the edge lost",
  "no-vehicle": "Vehicle not seen yet",
};

export function reasonText(reason) {
  return REASONS[reason] ?? String(reason ?? "").replaceAll("-", " ");
}

export function colourName(state) {
  return { green: "green", yellow: "amber", red: "red", dark: "dark", unknown: "unknown" }[state] ?? "unknown";
}

/** "12 s", "1:05" for a countdown; "—" when unknown. */
export function countdown(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "—";
  const s = Math.max(0, Math.ceil(seconds));
  return s < 100 ? `${s} s` : `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

export function clockTime(siteTime) {
  if (!Number.isFinite(siteTime)) return "—";
  // Simulated clocks start near 0: show seconds; real ones: UTC time of day.
  if (siteTime < 1e8) return `t = ${siteTime.toFixed(1)} s`;
  return new Date(siteTime * 1000).toISOString().slice(11, 19) + " UTC";
}
