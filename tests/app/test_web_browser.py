"""The pages in a real browser (Debian's headless Chromium driven by Playwright, never
``playwright install``) against a live server:

* ``/``: plan a trip by clicking two points on the map; the route and the table appear;
* the report at 390 px: no horizontal scroll, no chart text under 11 px;
* ``/redoc`` and ``/docs``: rendered with no request leaving the server (the ReDoc logo too).

Every request is routed: one to anything but the server fails the test; so does any console
error. Screenshots (desktop 1366x900 and phone 390x844) are kept under ``ci-artifacts/``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from tests.app.conftest import ROOT, SHORT_PLAN

pytestmark = pytest.mark.slow
CHROMIUM = Path("/usr/bin/chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
]
DESKTOP = {"width": 1366, "height": 900}
PHONE = {"width": 390, "height": 844}
ARTIFACTS = ROOT / "ci-artifacts"

if not CHROMIUM.exists() and not os.environ.get("CI"):
    pytest.skip(
        "Chromium is not installed (apt-get install chromium); runs in CI", allow_module_level=True
    )

# the smallest chart text on screen [px]: font size x the SVG's scale on screen, visible text only
MIN_CHART_TEXT_JS = """() => {
  let min = Infinity, n = 0;
  for (const t of document.querySelectorAll('svg text')) {
    if (!t.getClientRects().length || !t.textContent.trim()) continue;
    const m = t.getScreenCTM();
    min = Math.min(min, parseFloat(getComputedStyle(t).fontSize) * Math.hypot(m.a, m.b));
    n += 1;
  }
  return [min, n];
}"""


# the strictest policy the pages are built for: no inline script or style at all (the server's
# own policy may allow more; this one is set on the page and report documents by the test)
STRICT_CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; connect-src 'self'; "
    "base-uri 'none'; form-action 'self'"
)


class Watch:
    """Requests that left the server, console errors and page errors of one page (a CSP
    violation is a console error)."""

    def __init__(self, page, base: str, strict_csp: bool = True) -> None:
        self.external: list[str] = []
        self.errors: list[str] = []
        local = re.compile(r"^(" + re.escape(base) + r"/|data:|blob:|about:)")
        pages = re.compile(re.escape(base) + r"(/|/v1/plans/[^/]+/report(\?.*)?)$")

        def route(r):
            if not local.match(r.request.url):
                self.external.append(r.request.url)
                r.abort()
            elif strict_csp and pages.match(r.request.url):
                resp = r.fetch()
                r.fulfill(
                    response=resp, headers={**resp.headers, "content-security-policy": STRICT_CSP}
                )
            else:
                r.continue_()

        page.route("**/*", route)
        page.on(
            "console",
            lambda m: self.errors.append(f"console: {m.text}") if m.type == "error" else None,
        )
        page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))

    def check(self) -> None:
        assert not self.external, f"requests left the server: {self.external}"
        assert not self.errors, self.errors


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.exists(), "CI must have /usr/bin/chromium (.ci/run installs it)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def open_page(browser, live_server):
    pages = []

    def open_(viewport, strict_csp: bool = True):
        ctx = browser.new_context(viewport=viewport)
        page = ctx.new_page()
        pages.append((ctx, page))
        return page, Watch(page, live_server.url, strict_csp)

    yield open_
    for ctx, _ in pages:
        ctx.close()


def shot(page, name: str, full_page: bool = True) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=full_page)


@pytest.mark.parametrize("viewport,tag", [(DESKTOP, "desktop"), (PHONE, "phone")])
def test_plan_a_trip_by_clicking_the_map(open_page, live_server, viewport, tag):
    from playwright.sync_api import expect

    page, watch = open_page(viewport)
    page.goto(live_server.url + "/")
    expect(page.locator("body")).to_have_attribute("data-roads", "columbus", timeout=60_000)
    expect(page.locator(".leaflet-control-attribution")).to_contain_text("OpenStreetMap")
    assert (
        page.evaluate("document.querySelector('#map').clientHeight") > 250
    )  # the stylesheet applied
    shot(page, f"plan-page-{tag}")
    for s in ("aecms_preview", "dp"):  # keep the test's plan cheap
        page.locator(f"#strategy-{s}").set_checked(False)
    page.locator("#map").scroll_into_view_if_needed()
    box = page.locator("#map").bounding_box()
    assert box and box["width"] >= 300 and box["height"] >= 250
    # two clicks on the Columbus road map: origin, then destination (central Columbus is all streets)
    page.mouse.click(box["x"] + box["width"] * 0.45, box["y"] + box["height"] * 0.6)
    page.mouse.click(box["x"] + box["width"] * 0.6, box["y"] + box["height"] * 0.4)
    # a click snaps to the nearest road (a request to the server): wait for both points
    expect(page.locator("#destination")).not_to_have_value("", timeout=30_000)
    origin, dest = page.input_value("#origin"), page.input_value("#destination")
    assert re.fullmatch(r"-?\d+\.\d{5}, -?\d+\.\d{5}", origin) and re.fullmatch(
        r"-?\d+\.\d{5}, -?\d+\.\d{5}", dest
    )
    assert origin != dest
    expect(page.locator(".pin-origin")).to_be_visible()
    expect(page.locator(".pin-destination")).to_be_visible()
    page.locator("#submit").click()
    expect(page.locator("#result")).to_be_visible(timeout=120_000)
    rows = page.locator("#result-table tbody tr")
    expect(rows).to_have_count(2)
    expect(rows.first.locator("th")).to_contain_text("ev_cs")  # a readable name, then the id
    route = page.locator("path.route-line")
    expect(route).to_be_visible()
    rbox = route.bounding_box()
    assert rbox and max(rbox["width"], rbox["height"]) > 50  # the route, drawn across the map
    expect(page.locator("#result-links a", has_text="Report")).to_have_attribute(
        "href", re.compile(r"/report\?units=")
    )
    for img in page.locator("#result-charts img").all():
        img.scroll_into_view_if_needed()
        expect(img).to_have_js_property("complete", True)
        assert img.evaluate("i => i.naturalWidth") > 100
    assert page.evaluate("document.documentElement.scrollWidth <= innerWidth")
    shot(page, f"plan-page-result-{tag}")
    watch.check()


@pytest.fixture(scope="module")
def plan_id(live_server):
    import httpx

    r = httpx.post(
        live_server.url + "/v1/plans",
        json=SHORT_PLAN | {"strategies": ["ev_cs", "aecms", "aecms_preview"]},
        timeout=120,
    )
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.mark.parametrize("viewport,tag", [(PHONE, "phone"), (DESKTOP, "desktop")])
def test_report_reads_well(open_page, live_server, plan_id, viewport, tag):
    from playwright.sync_api import expect

    page, watch = open_page(viewport)
    page.goto(f"{live_server.url}/v1/plans/{plan_id}/report")
    expect(page.locator("h1")).to_have_text(f"Trip plan {plan_id}")
    expect(page.locator("#results tbody tr")).to_have_count(3)
    for name in ("route", "elevation", "velocity", "soc", "co2", "energy"):
        svg = page.locator(f"#plot-{name} svg").locator("visible=true")
        expect(svg).to_have_count(1)
        b = svg.bounding_box()
        assert b and b["width"] > 0.8 * min(viewport["width"] - 40, 900), (name, b)
    assert page.evaluate("document.documentElement.scrollWidth") <= page.evaluate("innerWidth")
    smallest, n = page.evaluate(MIN_CHART_TEXT_JS)
    assert n > 30 and smallest >= 11.0, (smallest, n)
    expect(page.locator("#plot-elevation")).to_contain_text("No elevation data for this region")
    expect(page.locator("#plot-energy")).to_contain_text("Energy audit")
    if tag == "phone":  # the table scrolls in its own box, not the page
        box = page.locator(".table-scroll")
        assert box.evaluate("e => e.scrollWidth > e.clientWidth") or box.evaluate(
            "e => e.clientWidth <= innerWidth"
        )
    shot(page, f"report-{tag}")
    watch.check()


@pytest.mark.parametrize("path,ready", [("/redoc", "h1"), ("/docs", ".swagger-ui .info .title")])
def test_api_docs_fully_offline(open_page, live_server, path, ready):
    from playwright.sync_api import expect

    page, watch = open_page(
        DESKTOP, strict_csp=False
    )  # Swagger UI and ReDoc need inline script and style
    page.goto(live_server.url + path)
    expect(page.locator(ready).first).to_contain_text("phev-planner", timeout=60_000)
    if path == "/redoc":
        logo = page.locator('img[alt="redocly logo"]')
        expect(logo).to_have_attribute("src", "/static/vendor/redoc/logo-mini.svg")
        expect(logo).to_have_js_property("complete", True)
        assert logo.evaluate("i => i.naturalWidth") > 0
    page.wait_for_timeout(500)  # late requests (badges, logos) would show up here
    shot(page, f"docs{path.replace('/', '-')}", full_page=False)
    watch.check()


# a street of each bundled region whose name must be written on the map at the default zoom
STREETS = {
    "columbus": ("Kinnear", "Kinnear Road"),
    "portland": ("Burnside", "Burnside"),
    "andorra": ("Carlemany", "Carlemany"),
}


@pytest.mark.parametrize("viewport,tag", [(DESKTOP, "desktop"), (PHONE, "phone")])
@pytest.mark.parametrize("region", ["columbus", "portland", "andorra"])
def test_labelled_map_and_place_search(open_page, live_server, viewport, tag, region):
    """Street names on the map at the region's default zoom; the search finds a street and sets
    the origin there; nothing leaves the server.

    The GeoJSON basemap drawn by Leaflet, the page's fallback where a browser has no WebGL
    (``?basemap=geojson``: this Chromium has WebGL even with ``--disable-gpu``, and draws the
    vector map otherwise, tested in test_web_vector.py)."""
    from playwright.sync_api import expect

    page, watch = open_page(viewport)
    page.goto(live_server.url + "/?basemap=geojson")
    expect(page.locator("body")).to_have_attribute("data-roads", "columbus", timeout=60_000)
    if region != "columbus":
        page.select_option("#region", region)
        expect(page.locator("body")).to_have_attribute("data-roads", region, timeout=60_000)
    mapbox = page.locator("#map")
    expect(mapbox).to_have_attribute("data-labels", re.compile(r"^[1-9]\d*$"), timeout=30_000)
    names = mapbox.get_attribute("data-label-names").split("|")
    assert len(names) >= 3, names  # several streets named at the default zoom
    # the labels' canvas covers the map (drawn at 11 px and more, with a white halo)
    canvas = page.locator("canvas.road-labels")
    cb = canvas.bounding_box()
    inner = mapbox.evaluate("e => [e.clientWidth, e.clientHeight]")
    assert cb and abs(cb["width"] - inner[0]) < 1 and abs(cb["height"] - inner[1]) < 1
    shot(page, f"map-{region}-{tag}", full_page=False)
    query, expected = STREETS[region]
    page.fill("#place-search", query)
    hit = page.locator("#place-results button", has_text=expected).first
    expect(hit).to_be_visible(timeout=30_000)
    shot(page, f"search-{region}-{tag}", full_page=False)
    hit.click()
    expect(page.locator("#status")).to_contain_text(expected)
    assert re.fullmatch(r"-?\d+\.\d{5}, -?\d+\.\d{5}", page.input_value("#origin"))
    expect(page.locator(".pin-origin")).to_be_visible()
    expect(page.locator(".pin-origin")).to_have_attribute("title", re.compile(re.escape(expected)))
    # zoomed in on the street: names on the map (in Columbus, Kinnear Road's beside the pin)
    expect(mapbox).to_have_attribute("data-labels", re.compile(r"^[1-9]\d*$"), timeout=15_000)
    if region == "columbus":
        expect(mapbox).to_have_attribute("data-label-names", re.compile(expected), timeout=15_000)
    shot(page, f"search-result-{region}-{tag}", full_page=False)
    watch.check()


@pytest.mark.parametrize("viewport,tag", [(DESKTOP, "desktop"), (PHONE, "phone")])
def test_result_explained_and_shared(open_page, live_server, viewport, tag):
    """An intersection typed into the search, a destination clicked; the answer in plain
    words, no "best" when every strategy is the same, cards on a phone; the page link opens
    the same plan; the recent-plans page lists it."""
    from playwright.sync_api import expect

    page, watch = open_page(viewport)
    page.goto(live_server.url + "/")
    expect(page.locator("body")).to_have_attribute("data-roads", "columbus", timeout=60_000)
    for s in ("aecms_preview", "dp"):
        page.locator(f"#strategy-{s}").set_checked(False)
    page.fill("#place-search", "Kinnear Road & Kenny Road")
    page.locator("#place-results button", has_text="Kinnear Road").first.click()
    page.fill("#place-search", "Olentangy River Road & Lane Avenue")
    expect(page.locator("#place-results button").first).to_be_visible(timeout=30_000)
    page.locator("#place-results button").first.click()
    assert page.input_value("#destination")
    page.fill("#soc_init", "90")
    page.locator("#soc_init").blur()
    page.locator("#submit").click()
    expect(page.locator("#result")).to_be_visible(timeout=120_000)
    summary = page.locator("#result-summary")
    expect(summary).to_contain_text("kWh")
    expect(summary).to_contain_text("arrive at")
    expect(summary).to_contain_text("leaving at 90 % charge")
    text = summary.inner_text()
    if "same result" in text:
        expect(page.locator("#result-table tr.best")).to_have_count(0)
    else:
        expect(page.locator("#result-table tr.best")).to_have_count(1)
    th = page.locator("#result-table tbody th").first
    assert th.get_attribute("title")  # the one-line tooltip
    if tag == "phone":
        assert (
            page.evaluate(
                "getComputedStyle(document.querySelector('#result-table tbody tr')).display"
            )
            == "block"
        )
        assert page.evaluate(
            "document.querySelector('.table-scroll').scrollWidth <= document.querySelector('.table-scroll').clientWidth + 1"
        )
    assert page.evaluate("document.documentElement.scrollWidth <= innerWidth")
    shot(page, f"plan-explained-{tag}")
    share = page.locator("#share-link").get_attribute("href")
    assert re.search(r"/\?plan=[\w-]+$", share)
    plan_id = share.rsplit("=", 1)[1]
    page2, watch2 = open_page(viewport)
    page2.goto(share)
    expect(page2.locator("#result-title")).to_have_text(f"Plan {plan_id}", timeout=60_000)
    expect(page2.locator(".pin-destination")).to_be_visible()
    page2.goto(live_server.url + "/plans")
    expect(page2.locator(f'a[href="/?plan={plan_id}"]')).to_be_visible()
    assert page2.evaluate("document.documentElement.scrollWidth <= innerWidth")
    shot(page2, f"recent-plans-{tag}")
    watch.check()
    watch2.check()
