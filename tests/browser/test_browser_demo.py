"""The HMI in Chromium against the real `tla demo` (active map, advisory, simulator, HMI).

One demo per module, started as a child process (`hmi.demo_process.DemoProcess`) at `SPEED`
simulated seconds per wall second, stopped with SIGINT (exit code 0 required). On the paper's
road with the MTLA (`tla scenario run scenarios/paper-corridor-4tl.json --driver mtla`: its CSV's
`warning` column), ego is told to speed up from t = 0.1 s to 24.5 s (s < 300 m, to make TL2's
green) and to slow down from 44.2 s to 86.9 s (561 m < s < 1001 m, TL3 turns red before it gets
there). At speed 4 the green lasts 6 s of wall time from the demo's start and the red begins
11 s in; the loop restarts every 150 simulated s (37.5 s), so a page that misses the first
green sees the next one within the generous timeout.

The reconnection after an HMI restart stays in `test_browser_driver.py` (an in-process HMI can
be restarted alone; the demo's cannot).
"""

from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from hmi.demo_process import DemoProcess

pytestmark = pytest.mark.zenoh

SPEED = 4.0
"""Simulated seconds per wall second."""
LOOP_S = 150.0
"""Simulated length of one demo loop on the paper road (next multiple of the 75 s cycle)."""
T = 15_000
"""Playwright timeout for things that do not wait on the scenario, ms."""
SCENARIO_T = int((LOOP_S + 90.0) / SPEED * 1000) + 15_000
"""Timeout for a warning that comes with the scenario: a whole loop more than needed, ms."""

RECORDER = """
window.tlaSeen = [];
document.addEventListener("DOMContentLoaded", () => {
  let last = null;
  window.tlaSocket.addEventListener("snapshot", (ev) => {
    const shown = document.querySelector("tla-warning").dataset.warning;
    if (shown === last) return;
    last = shown;
    const v = ev.detail.vehicle;
    window.tlaSeen.push({
      warning: shown,
      site_time: ev.detail.site_time,
      s_m: v?.s_m ?? null,
      speed: document.querySelector("#speed").textContent,
      advised: document.querySelector("#advised").textContent,
      targets: (v?.advisory?.targets ?? []).map((t) => t.signal_id),
      lights: Object.fromEntries(
        [...document.querySelectorAll("tla-lights .light")].map((row) => [
          row.dataset.signal,
          {
            state: row.querySelector("tla-countdown").dataset.state,
            aim: row.querySelector(".light-target").textContent,
          },
        ]),
      ),
    });
  });
});
"""
"""Installed before the driver page's scripts: logs every change of the shown warning with
the snapshot that caused it (runs after the page's own snapshot handler has rendered)."""

GREEN_THEN_RED = """
() => {
  const seen = window.tlaSeen ?? [];
  const g = seen.findIndex((e) => e.warning === "green");
  return g >= 0 && seen.slice(g).some((e) => e.warning === "red");
}
"""

TRAJECTORY_PIXELS = """
(sel) => {
  const c = document.querySelector(sel);
  const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
  const at = (x, y) => 4 * (y * c.width + x);
  // The "now" line (white, antialiased): the column with the most bright grey pixels.
  let nowX = 0, best = -1;
  for (let x = 0; x < c.width; x++) {
    let white = 0;
    for (let y = 0; y < c.height; y++) {
      const i = at(x, y);
      const grey = Math.abs(d[i] - d[i + 1]) < 12 && Math.abs(d[i + 1] - d[i + 2]) < 12;
      if (grey && d[i] > 120) white++;
    }
    if (white > best) { best = white; nowX = x; }
  }
  // The first vehicle's colour (#40c4ff): its trajectory left of now, its advised path right.
  const near = (i, r, g, b) =>
    Math.abs(d[i] - r) < 14 && Math.abs(d[i + 1] - g) < 14 && Math.abs(d[i + 2] - b) < 14;
  let past = 0, ahead = 0;
  for (let y = 0; y < c.height; y++) {
    for (let x = 0; x < c.width; x++) {
      if (near(at(x, y), 0x40, 0xc4, 0xff)) {
        if (x < nowX - 8) past++;
        else if (x > nowX + 8) ahead++;
      }
    }
  }
  return { nowX, nowWhite: best, width: c.width, height: c.height, past, ahead };
}
"""


@pytest.fixture(scope="module")
def demo(browser: Browser) -> Iterator[DemoProcess]:
    """`tla demo` at `SPEED`; Chromium is already up (`browser`) so no scenario time is lost."""
    process = DemoProcess(speed=SPEED).start()
    yield process
    code = process.stop()
    assert code == 0, f"tla demo exited with {code} after SIGINT:\n{process.output[-4000:]}"
    assert "Traceback" not in process.output, process.output[-4000:]


@pytest.fixture(scope="module")
def driver_page(browser: Browser, demo: DemoProcess) -> Iterator[Page]:
    """ego's driver view at 1024×768, opened as soon as the demo answers, recording warnings."""
    context = browser.new_context(viewport={"width": 1024, "height": 768})
    page = context.new_page()
    page.add_init_script(RECORDER)
    page.goto(f"{demo.base_url}/vehicle/ego")
    yield page
    context.close()


def _first(seen: list[dict[str, Any]], warning: str, after: int = 0) -> tuple[int, dict[str, Any]]:
    for k in range(after, len(seen)):
        if seen[k]["warning"] == warning:
            return k, seen[k]
    raise AssertionError(f"no {warning} warning after entry {after}: {seen}")


def _assert_aims_at_its_first_green(entry: dict[str, Any], signal: str) -> None:
    """The light the warning is about is aimed at its first green from now: the one on now
    if it is green, else the next."""
    light = entry["lights"][signal]
    expected = {"green": "aim: this green", "red": "aim: next green"}.get(light["state"])
    assert expected is not None and light["aim"] == expected, entry


def test_driver_sees_green_then_red_on_the_paper_road(driver_page: Page) -> None:
    page = driver_page
    page.wait_for_function(GREEN_THEN_RED, timeout=SCENARIO_T)
    seen: list[dict[str, Any]] = page.evaluate("window.tlaSeen")
    g, green = _first(seen, "green")
    _, red = _first(seen, "red", after=g)
    # Speeding up for the second light during the first 300 m (before TL1).
    assert green["s_m"] is not None and green["s_m"] < 300.0, seen
    assert "TL2" in green["targets"], seen
    assert int(green["advised"]) > int(green["speed"]), seen
    _assert_aims_at_its_first_green(green, "TL2")
    # Slowing down for the third light, between the second and the third.
    assert red["s_m"] is not None and 500.0 < red["s_m"] < 1000.0, seen
    assert "TL3" in red["targets"], seen
    assert int(red["advised"]) < int(red["speed"]), seen
    _assert_aims_at_its_first_green(red, "TL3")
    # Green first, then red, on one run of the road (a loop restart makes s drop).
    assert red["site_time"] > green["site_time"], seen
    assert red["site_time"] - green["site_time"] < LOOP_S, seen
    warning = page.locator("tla-warning")
    expect(warning).to_have_attribute("data-stale", "false")


def test_countdowns_follow_the_simulated_clock(driver_page: Page) -> None:
    page = driver_page
    expect(page.locator("body")).to_have_attribute("data-stale", "false", timeout=T)
    countdown = page.locator("tla-lights .light tla-countdown").first
    expect(countdown).not_to_have_attribute("data-remaining", "", timeout=T)
    read = """(el) => [el.dataset.state, parseFloat(el.dataset.remaining), performance.now()]"""

    def measure() -> tuple[str, str, float, float]:
        s1, r1, w1 = countdown.evaluate(read)
        page.wait_for_timeout(1500)
        s2, r2, w2 = countdown.evaluate(read)
        rate = (r1 - r2) / ((w2 - w1) / 1000.0)
        return s1, s2, rate, r2

    s1, s2, rate, remaining = measure()
    if s1 != s2:  # the light switched in between: measure again
        s1, s2, rate, remaining = measure()
    assert s1 == s2 and s1 in ("green", "red"), (s1, s2)
    # Counting down at the demo's speed: simulated seconds, not the browser's.
    assert 0.6 * SPEED < rate < 1.4 * SPEED, rate
    assert 0.0 <= remaining <= 40.0, remaining  # no phase of the paper's lights is longer


def test_operator_draws_the_corridor_with_ego(browser: Browser, demo: DemoProcess) -> None:
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        page = context.new_page()
        page.goto(demo.base_url + "/")
        diagram = page.locator("tla-time-space")
        expect(diagram).to_have_attribute("data-signals", "4", timeout=T)
        page.wait_for_function(
            "document.querySelector('tla-time-space').dataset.vehicles >= 1", timeout=T
        )
        row = page.locator("tla-vehicle-list tr[data-vehicle='ego']")
        expect(row.locator("a")).to_have_attribute("href", "/vehicle/ego", timeout=T)
        expect(page.locator("tla-health")).to_contain_text("4/4 fresh", timeout=T)
        expect(page.locator("tla-status")).to_have_attribute("data-status", "live")
        page.wait_for_timeout(500)  # a few frames on the site clock
        px = page.evaluate(TRAJECTORY_PIXELS, "tla-time-space canvas")
        assert px["nowWhite"] > 0.5 * px["height"], px  # the "now" line was found
        assert px["past"] > 150, px  # ego's trajectory so far
        assert px["ahead"] > 30, px  # and its advised path
    finally:
        context.close()
