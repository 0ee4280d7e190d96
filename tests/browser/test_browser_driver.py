"""The driver view in Chromium: warning, speeds, countdowns, stale data, reconnection, layout."""

import pytest
from playwright.sync_api import Browser, Page, expect

from hmi.testing import HmiSite, LiveVehicle, SimClock

pytestmark = pytest.mark.zenoh
T = 10_000
"""Playwright timeout, ms."""


def _open(page: Page, site: HmiSite, vehicle: LiveVehicle) -> None:
    page.goto(f"{site.base_url}/vehicle/{vehicle.vehicle_id}")
    expect(page.locator("body")).to_have_attribute("data-stale", "false", timeout=T)


def test_green_then_red_warning(page: Page, hmi_site: HmiSite, vehicle: LiveVehicle) -> None:
    vehicle.warning = "green"
    _open(page, hmi_site, vehicle)
    warning = page.locator("tla-warning")
    expect(warning).to_have_attribute("data-warning", "green", timeout=T)
    expect(warning).to_contain_text("SPEED UP")
    expect(page.locator("#speed")).to_have_text("40")  # 11 m/s
    expect(page.locator("#advised")).to_have_text("47")  # 13 m/s
    vehicle.warning = "red"
    expect(warning).to_have_attribute("data-warning", "red", timeout=T)
    expect(warning).to_contain_text("SLOW DOWN")
    expect(page.locator("#advised")).to_have_text("32")  # 9 m/s
    vehicle.warning = "none"
    expect(warning).to_have_attribute("data-kind", "keep", timeout=T)


def test_no_advice_shows_its_reason(page: Page, hmi_site: HmiSite, vehicle: LiveVehicle) -> None:
    vehicle.reason = "stale-spat"
    _open(page, hmi_site, vehicle)
    warning = page.locator("tla-warning")
    expect(warning).to_have_attribute("data-kind", "no-advice", timeout=T)
    expect(warning).to_have_attribute("data-warning", "none")
    expect(warning).to_contain_text("NO ADVICE")
    expect(warning).to_contain_text("Signal timing is out of date")
    expect(page.locator("#advised")).to_have_text("—")
    # The green a light is aimed at is advice too: not shown without advice.
    expect(page.locator("tla-lights .light").first).to_be_visible(timeout=T)
    aims = page.locator("tla-lights .light-target").all_text_contents()
    assert aims and not any(a.startswith("aim:") for a in aims), aims
    vehicle.reason = "ok"
    expect(page.locator("tla-lights .light-target").first).to_contain_text("aim:", timeout=T)


def test_countdowns_decrease_on_the_site_clock(
    page: Page, hmi_site: HmiSite, vehicle: LiveVehicle, site_clock: SimClock
) -> None:
    _open(page, hmi_site, vehicle)
    first = page.locator("tla-lights .light").first
    expect(first).to_have_attribute("data-signal", "TL1", timeout=T)
    countdown = first.locator("tla-countdown")
    expect(countdown).not_to_have_attribute("data-remaining", "", timeout=T)

    def read() -> tuple[str, float, float]:
        state = countdown.get_attribute("data-state") or ""
        remaining = float(countdown.get_attribute("data-remaining") or "nan")
        return state, remaining, site_clock.now()

    state1, r1, _ = read()
    page.wait_for_timeout(1200)
    state2, r2, t2 = read()
    if state2 != state1:  # the light switched in between: measure again
        state1, r1 = state2, r2
        page.wait_for_timeout(1200)
        state2, r2, t2 = read()
    assert state1 == state2
    assert 0.7 < r1 - r2 < 1.8, (r1, r2)
    # TL1 (green 0-40 s, red 40-75 s of each 75 s cycle): the countdown is the time left in
    # its phase on the simulated site clock, not on the browser's UNIX clock.
    u = t2 % 75.0
    expected = 40.0 - u if u < 40.0 else 75.0 - u
    assert state2 == ("green" if u < 40.0 else "red")
    assert abs(r2 - expected) < 0.6, (r2, expected)


def test_stale_shown_when_publications_stop(
    page: Page, hmi_site: HmiSite, vehicle: LiveVehicle
) -> None:
    vehicle.warning = "green"
    _open(page, hmi_site, vehicle)
    warning = page.locator("tla-warning")
    expect(warning).to_have_attribute("data-warning", "green", timeout=T)
    vehicle.paused.set()
    expect(page.locator("body")).to_have_attribute("data-stale", "true", timeout=T)
    expect(warning).to_have_attribute("data-warning", "none")
    expect(warning).to_have_attribute("data-stale", "true")
    banner = page.locator("#stale-banner")
    expect(banner).to_be_visible()
    expect(banner).to_contain_text("OUT OF DATE")
    vehicle.paused.clear()
    expect(page.locator("body")).to_have_attribute("data-stale", "false", timeout=T)
    expect(warning).to_have_attribute("data-warning", "green", timeout=T)


def test_page_reconnects_after_the_hmi_restarts(
    page: Page, hmi_site: HmiSite, vehicle: LiveVehicle
) -> None:
    vehicle.warning = "green"
    _open(page, hmi_site, vehicle)
    expect(page.locator("tla-warning")).to_have_attribute("data-warning", "green", timeout=T)
    page.evaluate(
        "window.seen = []; tlaSocket.addEventListener('status', e => seen.push(e.detail.status))"
    )
    hmi_site.restart()
    vehicle.warning = "red"
    expect(page.locator("tla-warning")).to_have_attribute("data-warning", "red", timeout=T)
    expect(page.locator("tla-status")).to_have_attribute("data-status", "live")
    seen = page.evaluate("window.seen")
    assert "offline" in seen and seen[-1] == "live", seen
    assert page.evaluate("tlaSocket.reconnects") >= 1


@pytest.mark.parametrize("viewport", [(1024, 768), (390, 844)], ids=["tablet", "phone"])
def test_layout_fits_tablet_and_phone(
    browser: Browser, hmi_site: HmiSite, vehicle: LiveVehicle, viewport: tuple[int, int]
) -> None:
    width, height = viewport
    context = browser.new_context(viewport={"width": width, "height": height})
    try:
        page = context.new_page()
        vehicle.warning = "red"
        _open(page, hmi_site, vehicle)
        expect(page.locator("tla-warning")).to_have_attribute("data-warning", "red", timeout=T)
        assert page.evaluate("document.documentElement.scrollWidth") <= width
        box = page.locator("tla-warning").bounding_box()
        assert box is not None
        assert box["x"] >= 0 and box["x"] + box["width"] <= width
        assert box["y"] + box["height"] <= height, "the warning is visible without scrolling"
        title_px = page.evaluate(
            "parseFloat(getComputedStyle(document.querySelector('.warning-title')).fontSize)"
        )
        assert title_px >= 32
        for row in page.locator("tla-lights .light").all():
            rb = row.bounding_box()
            assert rb is not None and rb["x"] + rb["width"] <= width
    finally:
        context.close()


SITE_CLOCK_CASES = """
async () => {
  const { SiteClock } = await import("/static/js/clock.js");
  const run = (rate, n, t0 = 100, l0 = 1000) => {
    const c = new SiteClock();
    for (let k = 0; k <= n; k++) c.update(t0 + rate * 0.2 * k, l0 + 0.2 * k);
    return c;
  };
  const fast = run(4, 15);  // a demo at --speed 4, a snapshot every 0.2 s
  const real = run(1.02, 15);  // a real site with some jitter
  const early = run(4, 5);  // less than the rate window seen yet
  const back = run(4, 15);
  back.update(3, 1003.2);  // a new run of the simulation
  const hold = run(4, 15);
  const shown = hold.now(1003.15);
  hold.update(shown - 0.3, 1003.16);  // a snapshot a little behind the extrapolation
  return {
    fastRate: fast.rate, fastNow: fast.now(1003.1), realRate: real.rate,
    earlyRate: early.rate, backRate: back.rate, backNow: back.now(1003.3),
    held: hold.now(1003.17) - shown,
  };
}
"""


def test_site_clock_follows_a_fast_simulation(page: Page, hmi_site: HmiSite) -> None:
    """Between snapshots the page's site clock runs at the measured rate of site time."""
    page.goto(f"{hmi_site.base_url}/vehicle/nobody")
    r = page.evaluate(SITE_CLOCK_CASES)
    assert r["fastRate"] == pytest.approx(4.0)
    assert r["fastNow"] == pytest.approx(100 + 0.8 * 15 + 4 * 0.1)
    assert r["realRate"] == 1.0
    assert r["earlyRate"] == 1.0
    assert r["backRate"] == 1.0 and r["backNow"] == pytest.approx(3.1)
    assert 0.0 <= r["held"] < 0.01
