"""The vector basemap in a real browser with WebGL (Debian's Chromium on SwiftShader, its
software GPU): MapLibre draws the region's own tiles, the road names are rendered symbols
(MapLibre's ``queryRenderedFeatures``, a decoder independent of gis.tiles), the map is not
blank, and nothing is fetched from outside the server. ``?basemap=geojson`` still gives the
GeoJSON basemap (the fallback of a browser without WebGL, tested in test_web_browser.py).

Screenshots (1366x900 and 390x844) go to ``ci-artifacts/vector-*.png``.
"""

from __future__ import annotations

import io
import re

import pytest

from tests.app.test_web_browser import CHROMIUM, DESKTOP, FLAGS, PHONE, STREETS, Watch, shot

pytestmark = pytest.mark.slow
GL_FLAGS = [f for f in FLAGS if f != "--disable-gpu"] + [
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


@pytest.fixture(scope="module")
def gl_browser():
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.exists(), "CI must have /usr/bin/chromium (.ci/run installs it)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=GL_FLAGS)
        yield b
        b.close()


@pytest.fixture
def open_gl(gl_browser, live_server):
    contexts = []

    def open_(viewport, path: str = "/"):
        ctx = gl_browser.new_context(viewport=viewport)
        contexts.append(ctx)
        page = ctx.new_page()
        watch = Watch(page, live_server.url)
        tiles: list[str] = []
        page.on("request", lambda r: tiles.append(r.url) if ".pbf" in r.url else None)
        page.goto(live_server.url + path)
        return page, watch, tiles

    yield open_
    for ctx in contexts:
        ctx.close()


def _distinct_colours(png: bytes) -> int:
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB").resize((200, 200))
    return len(img.getcolors(maxcolors=200 * 200) or [])


@pytest.mark.parametrize("viewport,tag", [(DESKTOP, "desktop"), (PHONE, "phone")])
@pytest.mark.parametrize("region", ["columbus", "portland", "andorra"])
def test_vector_map_draws_tiles_and_names(open_gl, viewport, tag, region):
    from playwright.sync_api import expect

    page, watch, requests = open_gl(viewport)
    body = page.locator("body")
    expect(body).to_have_attribute("data-roads", "columbus", timeout=90_000)
    if region != "columbus":
        page.select_option("#region", region)
        expect(body).to_have_attribute("data-roads", region, timeout=90_000)
    mapbox = page.locator("#map")
    expect(mapbox).to_have_attribute("data-basemap", "vector")
    expect(mapbox).to_have_attribute("data-labels", re.compile(r"^[1-9]\d*$"), timeout=30_000)
    # the names MapLibre drew (rendered symbols of the names layers) are the region's streets
    names = page.evaluate(
        """() => { const gl = window.phevVectorMap;
        const ids = gl.getStyle().layers.filter(l => l.type === 'symbol').map(l => l.id);
        return Array.from(new Set(gl.queryRenderedFeatures({layers: ids}).map(f => f.properties.name))); }"""
    )
    assert len(names) >= 3, names
    # the roads drawn by class (one feature per class and tile): major and secondary at least
    classes = page.evaluate(
        """() => { const gl = window.phevVectorMap;
        const ids = gl.getStyle().layers.filter(l => l.id.startsWith('road-')).map(l => l.id);
        return Array.from(new Set(gl.queryRenderedFeatures({layers: ids}).map(f => f.properties.class))); }"""
    )
    assert {"major", "secondary"} <= set(classes), classes
    assert any(re.search(r"/v1/regions/[a-z]+/tiles/\d+/\d+/\d+\.pbf$", u) for u in requests)
    assert any("/static/vendor/glyphs/" in u for u in requests)  # the shipped fonts
    # not a blank canvas: the drawn map has many colours (roads, labels, areas, background)
    assert _distinct_colours(mapbox.screenshot()) > 50
    # the Leaflet GeoJSON labels are not drawn on top
    assert page.locator("canvas.road-labels").count() == 0
    shot(page, f"vector-{region}-{tag}", full_page=False)
    if region == "columbus":  # the search zooms to the street, whose name is then drawn
        query, expected = STREETS[region]
        page.fill("#place-search", query)
        hit = page.locator("#place-results button", has_text=expected).first
        expect(hit).to_be_visible(timeout=30_000)
        hit.click()
        expect(mapbox).to_have_attribute(
            "data-label-names", re.compile(re.escape(expected)), timeout=30_000
        )
        shot(page, f"vector-search-{region}-{tag}", full_page=False)
    timing = page.evaluate(
        "() => { const t = performance.getEntriesByType('navigation')[0];"
        " return [t.domContentLoadedEventEnd, performance.now()]; }"
    )
    print(f"{region} {tag}: {len(requests)} .pbf requests; DOMContentLoaded {timing[0]:.0f} ms")
    watch.check()


def test_geojson_basemap_on_request(open_gl):
    from playwright.sync_api import expect

    page, watch, _ = open_gl(DESKTOP, "/?basemap=geojson")
    expect(page.locator("body")).to_have_attribute("data-roads", "columbus", timeout=90_000)
    mapbox = page.locator("#map")
    expect(mapbox).to_have_attribute("data-basemap", "geojson")
    expect(mapbox).to_have_attribute("data-labels", re.compile(r"^[1-9]\d*$"), timeout=30_000)
    assert page.locator("canvas.road-labels").count() == 1
    watch.check()
