// The vector basemap of a region: MapLibre GL drawing the region's own vector tiles
// (GET /v1/regions/{name}/tiles.json and its tiles/{z}/{x}/{y}.pbf) under Leaflet's pins and
// route, with road names from the glyphs this app ships (/static/vendor/glyphs). Nothing is
// fetched from elsewhere. Where the browser has no WebGL (or MapLibre fails to start) the
// page keeps the GeoJSON basemap of basemap.js: PhevVectorBasemap.supported() says which.
"use strict";

(function () {
  const GLYPHS = "/static/vendor/glyphs/{fontstack}/{range}.pbf";
  const WORKER = "/map-assets/maplibre-gl-csp-worker.js"; // served with a CSP that allows its fetches
  const REGULAR = ["DejaVu Sans Book"], BOLD = ["DejaVu Sans Bold"];
  //: road classes: [line colour, casing colour, width at z10, width at z16, min zoom]
  const ROADS = {
    service: ["#ffffff", "#d3ccc0", 0.5, 4, 14],
    minor: ["#ffffff", "#cbc3b5", 0.6, 7, 12],
    secondary: ["#f7e7a1", "#c9b46a", 1.2, 9, 10],
    major: ["#f4b86b", "#c78a3c", 1.8, 12, 0],
  };
  //: name labels: [font, size at z13, size at z17, min zoom, colour]
  const NAMES = {
    major: [BOLD, 12, 14, 10, "#3b2a10"],
    secondary: [BOLD, 11, 13.5, 12, "#333a40"],
    minor: [REGULAR, 10.5, 13, 13.5, "#333a40"],
    service: [REGULAR, 10, 12, 16, "#4a5258"],
  };

  function widths(w10, w16) {
    return ["interpolate", ["exponential", 1.6], ["zoom"], 10, w10, 16, w16, 19, w16 * 3];
  }

  function style(name, meta) {
    const src = "region";
    const layers = [
      { id: "background", type: "background", paint: { "background-color": "#f3f0ea" } },
      { id: "park", type: "fill", source: src, "source-layer": "park", paint: { "fill-color": "#d6ebc8", "fill-outline-color": "#b8d9a9" } },
      { id: "water", type: "fill", source: src, "source-layer": "water", paint: { "fill-color": "#b5d0ea", "fill-outline-color": "#8fb8de" } },
      { id: "waterway", type: "line", source: src, "source-layer": "waterway", paint: { "line-color": "#8fb8de", "line-width": ["interpolate", ["linear"], ["zoom"], 10, 1, 16, 4] } },
    ];
    const order = ["service", "minor", "secondary", "major"];
    for (const c of order) {
      const [, casing, w10, w16, minzoom] = ROADS[c];
      layers.push({
        id: `road-${c}-casing`, type: "line", source: src, "source-layer": "roads", minzoom: Math.max(minzoom, 12),
        filter: ["==", ["get", "class"], c], layout: { "line-cap": "round", "line-join": "round" },
        paint: { "line-color": casing, "line-width": ["interpolate", ["exponential", 1.6], ["zoom"], 12, w10 * 2 + 1, 16, w16 + 2, 19, w16 * 3 + 3] },
      });
    }
    for (const c of order) {
      const [color, , w10, w16, minzoom] = ROADS[c];
      layers.push({
        id: `road-${c}`, type: "line", source: src, "source-layer": "roads", minzoom: minzoom,
        filter: ["==", ["get", "class"], c], layout: { "line-cap": "round", "line-join": "round" },
        paint: { "line-color": c === "minor" || c === "service" ? ["step", ["zoom"], "#d9d2c5", 12, color] : color, "line-width": widths(w10, w16) },
      });
    }
    layers.push({
      id: "outline", type: "line", source: src, "source-layer": "outline",
      paint: { "line-color": "#5a6570", "line-width": 2, "line-dasharray": [3, 2.5] },
    });
    for (const c of order.slice().reverse()) {
      const [font, s13, s17, minzoom, color] = NAMES[c];
      layers.push({
        id: `name-${c}`, type: "symbol", source: src, "source-layer": "names", minzoom: minzoom,
        filter: ["==", ["get", "class"], c],
        layout: {
          "symbol-placement": "line", "text-field": ["get", "name"], "text-font": font,
          "text-size": ["interpolate", ["linear"], ["zoom"], 13, s13, 17, s17],
          "text-max-angle": 30, "symbol-spacing": 320, "text-padding": 4, "text-pitch-alignment": "viewport",
        },
        paint: { "text-color": color, "text-halo-color": "rgba(255,255,255,0.95)", "text-halo-width": 1.6 },
      });
    }
    return {
      version: 8, name: `phev-planner ${name}`, glyphs: location.origin + GLYPHS,
      sources: {
        [src]: {
          type: "vector", tiles: meta.tiles, minzoom: meta.minzoom, maxzoom: meta.maxzoom,
          bounds: meta.bounds, attribution: meta.attribution,
        },
      },
      layers: layers,
    };
  }

  // WebGL in this browser? (headless Chromium without a GPU may have none)
  function supported() {
    if (!window.maplibregl || !L.maplibreGL) return false;
    try {
      const c = document.createElement("canvas");
      return !!(c.getContext("webgl2") || c.getContext("webgl"));
    } catch (e) {
      return false;
    }
  }

  window.PhevVectorBasemap = {
    supported: supported,
    // a Leaflet layer drawing the region's tiles, or an Error (the caller falls back)
    load: async function (name) {
      const r = await fetch(`/v1/regions/${encodeURIComponent(name)}/tiles.json`);
      if (!r.ok) throw new Error(`tiles: HTTP ${r.status}`);
      const meta = await r.json();
      maplibregl.setWorkerUrl(WORKER);
      const layer = L.maplibreGL({ style: style(name, meta), interactive: false });
      // the plugin reads the attribution from its MapLibre map, which is gone by the time
      // Leaflet removes the layer's line: give Leaflet a constant one
      layer.getAttribution = () => meta.attribution;
      const nameLayers = Object.keys(NAMES).map((c) => `name-${c}`);
      return {
        layer: layer,
        meta: meta,
        gl: () => layer.getMaplibreMap(),
        // resolves when the map has drawn what is in view (tiles, glyphs, labels)
        idle: function () {
          const gl = layer.getMaplibreMap();
          return new Promise((resolve) => {
            if (!gl) { resolve(); return; }
            if (gl.loaded() && gl.areTilesLoaded() && !gl.isMoving()) { gl.once("idle", resolve); gl.triggerRepaint(); return; }
            gl.once("idle", resolve);
          });
        },
        // the road names drawn in view now (from the rendered symbols)
        names: function () {
          const gl = layer.getMaplibreMap();
          if (!gl || !gl.getStyle()) return [];
          const feats = gl.queryRenderedFeatures({ layers: nameLayers.filter((id) => gl.getLayer(id)) });
          return Array.from(new Set(feats.map((f) => f.properties.name)));
        },
      };
    },
  };
})();
