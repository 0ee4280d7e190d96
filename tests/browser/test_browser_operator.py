"""The operator view in Chromium: the time–space diagram is drawn, vehicles, friction, health."""

import pytest
from playwright.sync_api import Page, expect

from hmi.testing import HmiSite, LiveVehicle

pytestmark = pytest.mark.zenoh
T = 10_000

COUNT_PIXELS = """
(sel) => {
  const c = document.querySelector(sel);
  const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
  const near = (i, r, g, b) =>
    Math.abs(d[i] - r) < 14 && Math.abs(d[i + 1] - g) < 14 && Math.abs(d[i + 2] - b) < 14;
  let green = 0, red = 0, vehicle = 0, background = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (near(i, 0x1e, 0xd7, 0x60)) green++;
    else if (near(i, 0xff, 0x3b, 0x30)) red++;
    else if (near(i, 0x40, 0xc4, 0xff)) vehicle++;
    else if (near(i, 0x0d, 0x11, 0x17)) background++;
  }
  return { green, red, vehicle, background, total: d.length / 4 };
}
"""


def test_operator_draws_the_corridor(page: Page, hmi_site: HmiSite, vehicle: LiveVehicle) -> None:
    vehicle.warning = "green"
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(hmi_site.base_url + "/")
    diagram = page.locator("tla-time-space")
    expect(diagram).to_have_attribute("data-signals", "4", timeout=T)
    page.wait_for_function(
        "document.querySelector('tla-time-space').dataset.vehicles >= 1", timeout=T
    )
    page.wait_for_timeout(1500)  # a little trajectory
    px = page.evaluate(COUNT_PIXELS, "tla-time-space canvas")
    assert px["green"] > 300 and px["red"] > 300, px  # phase bars at the four stop lines
    assert px["vehicle"] > 20, px  # the first vehicle's trajectory and advised path
    assert px["background"] < 0.99 * px["total"], px
    row = page.locator(f"tla-vehicle-list tr[data-vehicle='{vehicle.vehicle_id}']")
    expect(row.locator(".chip")).to_have_attribute("data-warning", "green", timeout=T)
    expect(row.locator("a")).to_have_attribute("href", f"/vehicle/{vehicle.vehicle_id}")
    friction = page.locator("tla-friction")
    expect(friction).not_to_have_attribute("data-cells", "0", timeout=T)
    fpx = page.evaluate(COUNT_PIXELS, "tla-friction canvas")
    assert fpx["background"] < 0.95 * fpx["total"], fpx
    health = page.locator("tla-health")
    expect(health).to_contain_text("4/4 fresh", timeout=T)
    expect(page.locator("tla-status")).to_have_attribute("data-status", "live")


def test_docs_page_lists_the_api_offline(page: Page, hmi_site: HmiSite) -> None:
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(hmi_site.base_url + "/docs")
    expect(page.locator("#ops")).to_contain_text("/api/vehicles/{vehicle_id}", timeout=T)
    expect(page.locator("#schemas")).to_contain_text("VehicleView")
    assert all(u.startswith(hmi_site.base_url) for u in requests), requests
