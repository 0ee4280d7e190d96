// Signal phases from J2735-style MovementEvents, the same rules as hmi/timeline.py:
// a phase's end is likely_end, else min_end, else max_end; a phase without start starts where
// the previous one ends (the first: now); an open-ended phase stops the list.

export function eventEnd(ev) {
  return ev.likely_end ?? ev.min_end ?? ev.max_end ?? null;
}

/** [{state, start, end}] placed in site time (s). */
export function phasesFromEvents(events, tNow) {
  const phases = [];
  let cursor = tNow;
  for (const ev of events ?? []) {
    let start = ev.start ?? cursor;
    if (start === null || start === undefined) break;
    const prev = phases[phases.length - 1];
    if (prev && prev.end !== null) start = Math.max(start, prev.end);
    let end = eventEnd(ev);
    if (end !== null && end < start) end = start;
    phases.push({ state: ev.state, start, end });
    cursor = end;
    if (end === null) break;
  }
  return phases;
}

/** {state, at}: the colour at site time t and when it next switches (null: unknown). */
export function nextSwitch(events, t) {
  for (const ph of phasesFromEvents(events, t)) {
    if (ph.end === null || ph.end > t) return { state: ph.state, at: ph.end };
  }
  return { state: null, at: null };
}

/** The colour after the current phase, if listed. */
export function stateAfter(events, t) {
  const phases = phasesFromEvents(events, t);
  const k = phases.findIndex((ph) => ph.end === null || ph.end > t);
  return k >= 0 && k + 1 < phases.length ? phases[k + 1].state : null;
}

/** Which green the window starting at `t0` aims for, seen at site time t: 0 the green on now,
 * 1 the next one, 2 the one after, ...; the first listed green ending after `t0` (a window may
 * open a little after its green starts, or before it by a margin). null: none listed. */
export function greenOrdinal(events, t, t0) {
  let k = 0;
  for (const ph of phasesFromEvents(events, t)) {
    if (ph.end !== null && ph.end <= t) continue;
    if (ph.state !== "green") continue;
    const onNow = ph.start <= t;
    if (!onNow) k += 1;
    if (ph.end === null || ph.end > t0) return onNow ? 0 : k;
  }
  return null;
}
