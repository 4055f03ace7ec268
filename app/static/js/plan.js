// The plan page: a Leaflet map of the region's own roads (vector GeoJSON from this server, no
// tiles), origin/destination/via by click, drag or typing, POST /v1/plans as a job with
// progress, then the route, the results table and the charts. No inline script or style
// anywhere (the page runs under script-src 'self'; style-src 'self').
"use strict";

(function () {
  const $ = (sel) => document.querySelector(sel);
  const form = $("#plan-form");
  const regionSel = $("#region");
  const status = $("#status");
  const bar = $("#progress");
  const M_PER_MI = 1609.344, L_PER_GAL = 3.785411784, KG_PER_LB = 0.45359237;
  const ROAD_STYLE = {
    major: { color: "#7d7d7d", weight: 2.4 }, secondary: { color: "#9d9d9d", weight: 1.5 },
    minor: { color: "#c4c4c4", weight: 0.9 }, service: { color: "#d9d9d9", weight: 0.6 },
  };
  const state = { origin: null, destination: null, via: [], plan: null };
  let map, roadsLayer, routeLayer, svgRenderer, areaLayer, labelLayer, glBasemap, markers = [];
  const pointNames = { origin: "", destination: "", via: [] };

  function setStatus(text, isError) {
    status.textContent = text;
    status.classList.toggle("error", Boolean(isError));
  }

  function fmtPoint(p) { return p ? `${p[0].toFixed(5)}, ${p[1].toFixed(5)}` : ""; }

  function parsePoint(text) {
    const parts = text.split(",").map((s) => s.trim()).filter((s) => s.length);
    if (parts.length !== 2) return null;
    const lat = Number(parts[0]), lon = Number(parts[1]);
    if (!Number.isFinite(lat) || !Number.isFinite(lon) || Math.abs(lat) > 90 || Math.abs(lon) > 180) return null;
    return [lat, lon];
  }

  function regionBounds() {
    const b = regionSel.selectedOptions[0].dataset.bounds.split(",").map(Number);
    return L.latLngBounds([b[1], b[0]], [b[3], b[2]]);
  }

  function clickMode() { return form.querySelector("input[name=clickmode]:checked").value; }
  function setClickMode(v) { form.querySelector(`#mode-${v}`).checked = true; }

  function pin(kind, label) {
    return L.divIcon({ className: `pin pin-${kind}`, html: label, iconSize: [24, 24], iconAnchor: [12, 12] });
  }

  function syncInputs() {
    $("#origin").value = fmtPoint(state.origin);
    $("#destination").value = fmtPoint(state.destination);
    $("#via").value = state.via.map(fmtPoint).join("\n");
  }

  function drawMarkers() {
    markers.forEach((m) => m.remove());
    markers = [];
    const add = (p, kind, label, title, onMove) => {
      const m = L.marker(p, { icon: pin(kind, label), draggable: true, keyboard: true, title: title, alt: title });
      m.on("dragend", () => { const ll = m.getLatLng(); onMove([ll.lat, ll.lng]); syncInputs(); });
      m.addTo(map);
      markers.push(m);
    };
    const named = (what, n) => (n ? `${what}: ${n}` : what);
    if (state.origin) add(state.origin, "origin", "A", named("origin", pointNames.origin), (p) => { state.origin = p; pointNames.origin = ""; });
    state.via.forEach((p, i) => add(p, "via", String(i + 1), named(`via ${i + 1}`, pointNames.via[i]), (q) => { state.via[i] = q; pointNames.via[i] = ""; }));
    if (state.destination) add(state.destination, "destination", "B", named("destination", pointNames.destination), (p) => { state.destination = p; pointNames.destination = ""; });
    if (labelLayer) labelLayer.redraw(); // labels move out from under the pins
  }

  function setPoint(p, label) {
    const mode = clickMode();
    if (mode === "origin") { state.origin = p; pointNames.origin = label || ""; setClickMode(state.destination ? "via" : "destination"); }
    else if (mode === "destination") { state.destination = p; pointNames.destination = label || ""; setClickMode("via"); }
    else { state.via.push(p); pointNames.via.push(label || ""); }
    syncInputs();
    drawMarkers();
  }

  function readInputs() {
    const o = $("#origin").value.trim(), d = $("#destination").value.trim();
    state.origin = o ? parsePoint(o) : null;
    state.destination = d ? parsePoint(d) : null;
    state.via = $("#via").value.split("\n").map((s) => s.trim()).filter((s) => s).map(parsePoint);
    const bad = [];
    if (o && !state.origin) bad.push("origin");
    if (d && !state.destination) bad.push("destination");
    if (state.via.some((p) => !p)) bad.push("a via point");
    state.via = state.via.filter((p) => p);
    drawMarkers();
    return bad;
  }

  async function loadRoads() {
    const name = regionSel.value;
    const opt = regionSel.selectedOptions[0];
    map.attributionControl.setPrefix('<a href="https://leafletjs.com" title="A JavaScript library for interactive maps">Leaflet</a>');
    if (roadsLayer) { roadsLayer.remove(); roadsLayer = null; }
    if (glBasemap) { glBasemap.layer.remove(); glBasemap = null; }
    map.fitBounds(regionBounds());
    setStatus(`Loading the roads of ${name}…`);
    if (await loadVector(name, opt)) return;
    try {
      const r = await fetch(`/v1/regions/${encodeURIComponent(name)}/roads.geojson`);
      if (!r.ok) throw new Error(`roads: HTTP ${r.status}`);
      const gj = await r.json();
      if (regionSel.value !== name) return; // the user switched region meanwhile
      roadsLayer = L.geoJSON(gj, {
        style: (f) => ROAD_STYLE[f.properties.group] || ROAD_STYLE.minor,
        interactive: false, attribution: opt.dataset.attribution,
      }).addTo(map);
      roadsLayer.bringToBack();
      await loadBasemap(name);
      map.getContainer().dataset.basemap = "geojson";
      document.body.dataset.roads = name; // loaded (the browser test waits for it)
      $("#attribution-note").textContent = `Map data of ${name}: ${opt.dataset.attribution}. ` +
        "Roads, names, water and parks drawn from the region's own OpenStreetMap data (no map tiles: this browser has no WebGL); " +
        "map library Leaflet (BSD-2-Clause), served by this app.";
      setStatus("");
    } catch (e) {
      setStatus(`Could not load the roads: ${e.message}`, true);
    }
  }

  // The vector basemap (MapLibre GL on the region's own tiles) where the browser has WebGL;
  // false when it cannot be had (then the GeoJSON basemap is drawn). ?basemap=geojson asks
  // for the GeoJSON one.
  async function loadVector(name, opt) {
    const V = window.PhevVectorBasemap;
    if (!V || !V.supported() || new URLSearchParams(location.search).get("basemap") === "geojson") return false;
    if (areaLayer) { areaLayer.remove(); areaLayer = null; }
    if (labelLayer) { labelLayer.remove(); labelLayer = null; }
    let b = null;
    try {
      b = await V.load(name);
      if (regionSel.value !== name) return true;
      b.layer.addTo(map);
      b.layer.getContainer().classList.add("vector-basemap");
      glBasemap = b;
      window.phevVectorMap = b.gl(); // for the browser test's queryRenderedFeatures
      const box = map.getContainer();
      const publish = () => { // what is written on the map (read by the browser test)
        const names = b.names();
        box.dataset.labels = String(names.length);
        box.dataset.labelNames = names.join("|");
        box.dataset.zoom = String(map.getZoom());
      };
      await Promise.race([b.idle(), new Promise((resolve) => setTimeout(resolve, 20000))]);
      if (!state.plan) {
        const c = b.meta.center;
        for (let z = map.getZoom() + 1; b.names().length < 6 && z <= 16; z += 1) {
          map.setView([c[1], c[0]], z, { animate: false });
          await Promise.race([b.idle(), new Promise((resolve) => setTimeout(resolve, 5000))]);
        }
      }
      publish();
      b.gl().on("idle", publish);
      box.dataset.basemap = "vector";
      document.body.dataset.roads = name; // loaded (the browser test waits for it)
      $("#attribution-note").textContent = `Map data of ${name}: ${opt.dataset.attribution}. ` +
        "Roads, names, water and parks drawn from vector tiles of the region's own OpenStreetMap data, served by this app; " +
        "map libraries Leaflet (BSD-2-Clause) and MapLibre GL JS (BSD-3-Clause), fonts DejaVu.";
      setStatus("");
      return true;
    } catch (e) {
      console.warn(`vector basemap unavailable, drawing GeoJSON: ${e.message}`);
      if (b && glBasemap === b) { b.layer.remove(); glBasemap = null; }
      return false;
    }
  }

  async function loadBasemap(name) {
    if (areaLayer) { areaLayer.remove(); areaLayer = null; }
    if (labelLayer) { labelLayer.remove(); labelLayer = null; }
    try {
      const b = await window.PhevBasemap.load(map, name);
      if (regionSel.value !== name) return;
      areaLayer = b.areas.addTo(map);
      areaLayer.bringToBack();
      b.labels.obstacles = () => markers.map((m) => map.latLngToContainerPoint(m.getLatLng()));
      labelLayer = b.labels.addTo(map);
      firstView(b.centre);
    } catch (e) {
      setStatus(`Could not load the street names: ${e.message}`, true);
    }
  }

  // Typed points that lie in another region choose it (the points are kept)
  function followPoints() {
    const pts = [state.origin, state.destination, ...state.via].filter((p) => p);
    if (!pts.length) return;
    const holds = (o) => {
      const b = o.dataset.bounds.split(",").map(Number);
      return pts.every((p) => p[1] >= b[0] && p[1] <= b[2] && p[0] >= b[1] && p[0] <= b[3]);
    };
    if (holds(regionSel.selectedOptions[0])) return;
    const other = Array.from(regionSel.options).find(holds);
    if (!other) return;
    regionSel.value = other.value;
    if (routeLayer) { routeLayer.remove(); routeLayer = null; }
    loadRoads().then(() => {
      map.fitBounds(L.latLngBounds(pts.map((p) => L.latLng(p[0], p[1]))).pad(0.3), { maxZoom: 15 });
      setStatus(`Region ${other.value}: the points lie there.`);
    });
  }

  // The first view of a region: all of it, unless too few road names fit at that zoom (a
  // phone, a region of mountain roads); then closer, on the middle of its roads, until six do.
  function firstView(centre) {
    if (state.plan) return;
    const ll = centre ? [centre[1], centre[0]] : map.getCenter();
    for (let z = map.getZoom() + 1; labelLayer.drawn.length < 6 && z <= 15; z += 1) {
      map.setView(ll, z, { animate: false });
    }
  }

  // ---- a click snaps to the nearest road and names it ------------------------------------
  async function clickAt(lat, lon) {
    const name = regionSel.value;
    try {
      const r = await fetch(`/v1/regions/${encodeURIComponent(name)}/nearest?lat_deg=${lat}&lon_deg=${lon}`,
        { headers: { accept: "application/json" } });
      const data = await r.json();
      if (!r.ok) { setStatus(problemText(data), true); return; }
      const mode = clickMode();
      setPoint([data.lat_deg, data.lon_deg], data.name);
      setStatus(`${mode === "via" ? "Via point" : mode[0].toUpperCase() + mode.slice(1)}: ${data.name}` +
        (data.distance_m >= 1 ? ` (${Math.round(data.distance_m)} m from the click)` : ""));
    } catch (e) {
      setStatus(`Could not find the nearest road: ${e.message}`, true);
    }
  }

  // ---- place search -------------------------------------------------------------------------
  let searchTimer = null, searchSeq = 0;
  async function searchPlaces() {
    const q = $("#place-search").value.trim(), list = $("#place-results"), seq = ++searchSeq;
    if (q.length < 2) { list.hidden = true; list.replaceChildren(); return; }
    try {
      const r = await fetch(`/v1/regions/${encodeURIComponent(regionSel.value)}/places?q=${encodeURIComponent(q)}&limit=8`,
        { headers: { accept: "application/json" } });
      const data = await r.json();
      if (seq !== searchSeq) return; // a newer query is on its way
      list.replaceChildren();
      if (!r.ok) { list.append(cell("li", problemText(data), "none")); list.hidden = false; return; }
      if (!data.length) list.append(cell("li", `Nothing in ${regionSel.value} matches "${q}".`, "none"));
      data.forEach((p) => {
        const li = document.createElement("li");
        const b = document.createElement("button");
        b.type = "button"; b.className = "place";
        b.append(cell("span", p.name, "place-name"), " ", cell("span", p.kind, "place-kind"));
        b.addEventListener("click", () => {
          const mode = clickMode();
          setPoint([p.lat_deg, p.lon_deg], p.name);
          map.setView([p.lat_deg, p.lon_deg], Math.max(map.getZoom(), 16));
          setStatus(`${mode === "via" ? "Via point" : mode[0].toUpperCase() + mode.slice(1)}: ${p.name}`);
          list.hidden = true; $("#place-search").value = "";
        });
        li.append(b);
        list.append(li);
      });
      list.hidden = false;
    } catch (e) {
      setStatus(`Search failed: ${e.message}`, true);
    }
  }

  function body() {
    const strategies = Array.from(form.querySelectorAll("input[name=strategies]:checked")).map((x) => x.value);
    const b = {
      origin: { lat_deg: state.origin[0], lon_deg: state.origin[1] },
      destination: { lat_deg: state.destination[0], lon_deg: state.destination[1] },
      via: state.via.map((p) => ({ lat_deg: p[0], lon_deg: p[1] })),
      region: regionSel.value, vehicle: $("#vehicle").value, strategies: strategies,
      route_cost: $("#route_cost").value, driver: $("#driver").value, use_grade: $("#use_grade").checked,
    };
    const rt = $("#round_trips").value.trim();
    if (rt) b.round_trips = Number(rt);
    const soc = $("#soc_init").value.trim();
    if (soc) b.soc_init = Number(soc) / 100;
    const eco = $("#eco");
    if (eco && eco.checked) b.eco_velocity = { time_slack: Number($("#time_slack").value || 0) };
    return b;
  }

  function problemText(p) {
    let t = p.detail || p.title || "request failed";
    if (Array.isArray(p.errors) && p.errors.length) t = p.errors.map((e) => `${e.field}: ${e.message}`).join("\n");
    return t;
  }

  const sleep = (ms) => new Promise((res) => setTimeout(res, ms));

  async function submit(ev) {
    ev.preventDefault();
    const bad = readInputs();
    if (bad.length) { setStatus(`Cannot read ${bad.join(", ")}: type "lat, lon" in degrees, e.g. 39.9981, -83.04`, true); return; }
    if (!state.origin || !state.destination) { setStatus("Set an origin and a destination (click the map or type lat, lon).", true); return; }
    if (!form.querySelector("input[name=strategies]:checked")) { setStatus("Choose at least one strategy.", true); return; }
    const button = $("#submit");
    button.disabled = true;
    bar.hidden = false; bar.value = 0;
    setStatus("Submitting…");
    try {
      let r = await fetch("/v1/plans", {
        method: "POST", headers: { "content-type": "application/json", prefer: "respond-async", accept: "application/json" },
        body: JSON.stringify(body()),
      });
      let data = await r.json();
      if (!r.ok) { setStatus(problemText(data), true); return; }
      if (r.status === 202) {
        const jobUrl = data.links.self;
        while (data.status === "queued" || data.status === "running") {
          bar.value = data.progress || 0;
          setStatus(`${data.status}: ${data.stage} (${Math.round(100 * (data.progress || 0))} %)`);
          await sleep(400);
          r = await fetch(jobUrl, { headers: { accept: "application/json" } });
          data = await r.json();
          if (!r.ok) { setStatus(problemText(data), true); return; }
        }
        if (data.status !== "succeeded") { setStatus(problemText(data.error || {}), true); return; }
        bar.value = 1;
        r = await fetch(data.links.plan, { headers: { accept: "application/json" } });
        data = await r.json();
        if (!r.ok) { setStatus(problemText(data), true); return; }
      }
      state.plan = data;
      history.replaceState(null, "", `/?plan=${encodeURIComponent(data.id)}`);
      const country = regionSel.selectedOptions[0].dataset.country;
      if (!$("#units").dataset.touched) $("#units").value = country === "US" ? "us" : "si";
      showPlan();
      $("#result").scrollIntoView({ block: "start" });
      setStatus(`Planned in ${data.timings_s && data.timings_s.total ? data.timings_s.total.toFixed(1) + " s" : "—"}.`);
    } catch (e) {
      setStatus(`The request failed: ${e.message}`, true);
    } finally {
      button.disabled = false;
      bar.hidden = true;
    }
  }

  function cell(tag, text, cls) {
    const c = document.createElement(tag);
    c.textContent = text;
    if (cls) c.className = cls;
    return c;
  }

  function strategyLabel(n) {
    const l = document.querySelector(`label[for="strategy-${n}"]`);
    return (l && l.dataset.name) || n;
  }
  function strategyTip(n) {
    const l = document.querySelector(`label[for="strategy-${n}"]`);
    return (l && l.title) || "";
  }
  // "dem:portland-ned.tif" is a file name: say what the elevation comes from
  function gradeText(p) {
    const src = p.elevation.grade_source || "none";
    if (src === "none") return "no elevation data for this region (flat)";
    const m = /elevation: ([^;]+)/.exec(p.attribution || "");
    return `road grade from the region's elevation model${m ? ` (${m[1].trim()})` : ""}`;
  }

  function fmt(x, digits) { return x === null || x === undefined ? "n/a" : Number(x).toFixed(digits); }

  function showPlan() {
    const p = state.plan, us = $("#units").value === "us";
    const dist = (m) => (us ? m / M_PER_MI : m / 1000), dUnit = us ? "mi" : "km";
    if (routeLayer) routeLayer.remove();
    // the route in SVG (one element, styled and testable); the many roads stay on the canvas
    routeLayer = L.geoJSON(p.route.geojson, {
      renderer: svgRenderer, style: { color: "#1f5fbf", weight: 5, opacity: 0.9, className: "route-line" },
    }).addTo(map);
    map.fitBounds(routeLayer.getBounds(), { padding: [30, 30] });
    $("#result").hidden = false;
    $("#result-title").textContent = `Plan ${p.id}`;
    const rt = p.trip.round_trips ? `, ${p.trip.round_trips} round trips` : "";
    const names = Object.keys(p.strategies);
    const fuelText = (s) => {
      if (s.fuel_gal == null) return "fuel n/a";
      if (s.fuel_gal < 1e-4) return "no fuel";
      return us ? `${fmt(s.fuel_gal, 2)} gal of fuel` : `${fmt(s.fuel_gal * L_PER_GAL, 2)} L of fuel`;
    };
    const plain = (s) => `${fmt(s.grid_energy_kwh, 1)} kWh, ${fuelText(s)}, arrive at ${fmt(100 * s.soc_final, 0)} %`;
    // the same answer from every strategy: CO2 within 0.5 g (or 0.2 %) and the same fuel
    const co2s = names.map((n) => p.strategies[n].co2_g ?? NaN);
    const spread = Math.max(...co2s) - Math.min(...co2s);
    const allSame = names.length > 1 && Number.isFinite(spread) && spread <= Math.max(0.5, 0.002 * Math.max(...co2s));
    const cd = p.charge_depletion || {};
    const best = names.reduce((a, b) => ((p.strategies[b].co2_g ?? Infinity) < (p.strategies[a].co2_g ?? Infinity) ? b : a));
    const lead = allSame ? names[0] : best;
    const start = p.strategies[lead].soc_initial;
    let verdict;
    if (allSame && cd.within_all_electric_range) {
      verdict = "This trip is within the all-electric range: every strategy drives it on the battery alone, so all give the same result and none is best.";
    } else if (allSame) {
      verdict = "Every strategy gives the same result on this trip, so none is best.";
    } else {
      verdict = `Lowest CO2: ${strategyLabel(best)} (${plain(p.strategies[best])}).`;
    }
    $("#result-summary").replaceChildren(
      cell("strong", allSame ? `${plain(p.strategies[lead])}.` : verdict), " ",
      allSame ? verdict + " " : "",
      `Route ${fmt(dist(p.route.length_m), 2)} ${dUnit} by ${p.route.cost}; ` +
      `trip ${fmt(dist(p.trip.distance_m), 2)} ${dUnit}, ${fmt(p.trip.duration_s / 60, 1)} min${rt}` +
      (start != null ? `, leaving at ${fmt(100 * start, 0)} % charge` : "") + `. Grade: ${gradeText(p)}.`);
    const head = $("#result-table thead"), tbody = $("#result-table tbody");
    head.replaceChildren(); tbody.replaceChildren();
    const tr = document.createElement("tr");
    const cols = ["strategy", "in plain words", `CO2 [g/${dUnit}]`, `CO2 [${us ? "lb" : "kg"}]`, `fuel [${us ? "gal" : "L"}]`, "grid [kWh]", "SOC end"];
    cols.forEach((h) => { const th = cell("th", h); th.scope = "col"; tr.append(th); });
    head.append(tr);
    $("#result-table").classList.toggle("no-best", allSame);
    names.forEach((n) => {
      const s = p.strategies[n], row = document.createElement("tr");
      if (n === best && !allSame) row.className = "best";
      const th = cell("th", strategyLabel(n)); th.scope = "row"; th.title = strategyTip(n);
      th.append(" ", cell("code", n, "strategy-id"));
      if (n === best && !allSame) th.append(" ", cell("span", "lowest CO2", "badge"));
      row.append(th);
      const rate = s.co2_g_per_mi == null ? null : (us ? s.co2_g_per_mi : s.co2_g_per_mi * 1000 / M_PER_MI);
      const mass = s.co2_g == null ? null : (us ? s.co2_g / 1000 / KG_PER_LB : s.co2_g / 1000);
      const fuel = s.fuel_gal == null ? null : (us ? s.fuel_gal : s.fuel_gal * L_PER_GAL);
      [plain(s), fmt(rate, 1), fmt(mass, 2), fmt(fuel, 3), fmt(s.grid_energy_kwh, 2), fmt(s.soc_final, 3)]
        .forEach((v, i) => { const td = cell("td", v, i === 0 ? "plain" : ""); td.dataset.label = cols[i + 1]; row.append(td); });
      tbody.append(row);
    });
    const links = $("#result-links");
    links.replaceChildren();
    const units = us ? "us" : "si";
    const link = (href, text) => { const a = document.createElement("a"); a.href = href; a.textContent = text; return a; };
    const share = `${location.origin}/?plan=${encodeURIComponent(p.id)}`;
    const shareLink = link(share, "Link to this plan");
    shareLink.id = "share-link";
    links.append(shareLink, " · ", link(`${p.links.report}?units=${units}`, "Report"), " · ", link(p.links.self, "JSON"), " · ",
      link(`${p.links.self}?format=csv`, "results CSV"), " · ", link(p.links.route, "GeoJSON"), " · traces (CSV): ");
    names.forEach((n, i) => { if (i) links.append(", "); links.append(link(p.links.traces[n], n)); });
    const charts = $("#result-charts");
    charts.replaceChildren();
    const captions = { soc: "State of charge against distance, with SOC_ref", co2: "CO2 per distance by strategy",
      elevation: "Elevation and grade", velocity: "Predicted velocity", eco: "Predicted and eco velocity" };
    ["soc", "co2", "elevation", "velocity"].concat(p.eco ? ["eco"] : []).forEach((c) => {
      const fig = document.createElement("figure");
      fig.className = "chart";
      fig.append(cell("figcaption", captions[c]));
      const img = document.createElement("img");
      img.src = `/v1/plans/${p.id}/plots/${c}.svg?units=${units}&size=${charts.clientWidth < 600 ? "narrow" : "wide"}`;
      img.alt = `${c} chart of plan ${p.id}`;
      img.loading = "lazy";
      fig.append(img);
      charts.append(fig);
    });
  }

  // a plan's shareable page link: /?plan=ID shows it on the map with its points
  async function openPlan(id) {
    try {
      const r = await fetch(`/v1/plans/${encodeURIComponent(id)}`, { headers: { accept: "application/json" } });
      const data = await r.json();
      if (!r.ok) { setStatus(problemText(data), true); loadRoads(); return; }
      if (Array.from(regionSel.options).some((o) => o.value === data.region)) regionSel.value = data.region;
      await loadRoads();
      state.origin = [data.origin.lat_deg, data.origin.lon_deg];
      state.destination = [data.destination.lat_deg, data.destination.lon_deg];
      state.via = (data.options && data.options.via || []).map((v) => (Array.isArray(v) ? v : [v.lat_deg, v.lon_deg]));
      syncInputs(); drawMarkers(); setClickMode("via");
      state.plan = data;
      const country = regionSel.selectedOptions[0].dataset.country;
      $("#units").value = country === "US" ? "us" : "si";
      showPlan();
      setStatus(`Plan ${data.id}.`);
    } catch (e) {
      setStatus(`Could not open plan ${id}: ${e.message}`, true);
    }
  }

  function init() {
    map = L.map("map", { preferCanvas: true, keyboard: true, zoomSnap: 0.25 });
    svgRenderer = L.svg({ padding: 0.5 });
    map.fitBounds(regionBounds());
    // clicks are answered in order (each waits for the road it snaps to)
    let clicks = Promise.resolve();
    map.on("click", (e) => { clicks = clicks.then(() => clickAt(e.latlng.lat, e.latlng.lng)); });
    $("#place-search").addEventListener("input", () => { clearTimeout(searchTimer); searchTimer = setTimeout(searchPlaces, 250); });
    $("#place-search").addEventListener("keydown", (e) => {
      if (e.key === "Enter") { e.preventDefault(); clearTimeout(searchTimer); searchPlaces(); }
      if (e.key === "ArrowDown") { const b = $("#place-results button"); if (b) { e.preventDefault(); b.focus(); } }
    });
    regionSel.addEventListener("change", () => {
      state.origin = null; state.destination = null; state.via = []; pointNames.origin = ""; pointNames.destination = ""; pointNames.via = [];
      syncInputs(); drawMarkers(); setClickMode("origin");
      if (routeLayer) { routeLayer.remove(); routeLayer = null; }
      loadRoads();
    });
    ["#origin", "#destination", "#via"].forEach((s) => $(s).addEventListener("change", () => { readInputs(); followPoints(); }));
    $("#use-centre").addEventListener("click", () => { const c = map.getCenter(); setPoint([c.lat, c.lng]); });
    $("#clear-points").addEventListener("click", () => {
      state.origin = null; state.destination = null; state.via = []; pointNames.origin = ""; pointNames.destination = ""; pointNames.via = []; syncInputs(); drawMarkers(); setClickMode("origin");
    });
    $("#units").addEventListener("change", () => { $("#units").dataset.touched = "1"; if (state.plan) showPlan(); });
    form.addEventListener("submit", submit);
    const shared = new URLSearchParams(location.search).get("plan");
    if (shared) openPlan(shared); else loadRoads();
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", init);
  else init();
})();
