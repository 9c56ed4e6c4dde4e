"""The viewer page's own style and script (:mod:`wmrsim.viz.html`), as text.

Two scripts. :data:`PREVIEW` runs first, before plotly's JavaScript is even compiled: it
parses the page's JSON block (``#wmrsim-data``), draws the paths on a canvas at once (the
title, the run's trails and reference, or a sweep's kept paths), lets the browser paint, and
only then loads plotly — inline from the page (``#wmrsim-plotly``, a non-executed script
block) or from a shared file beside the pages (``data-src``) — and calls :data:`SCRIPT`'s
``wmrsimMain``. :data:`SCRIPT` draws with plotly and moves the robot with ``Plotly.restyle``
(one call per displayed frame) and the time cursors with ``Plotly.relayout``; the preview is
removed once the first plot is drawn. It exposes ``window.wmrsim`` (``data``, ``frame``,
``setFrame(i)``, ``select(i)``, ``time()``, ``ready``, ``timing`` — with ``preview_ms``,
the preview painted) for scripting and for the browser tests.
"""

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0;padding:8px 14px;
 color:#222;background:#fff}
h1{font-size:1.25em;margin:4px 0}
.status{font-size:.92em;margin:2px 0}.status.failed{color:#b00020}.status.event{color:#8a5a00}
.notes{font-size:.85em;color:#555;margin:2px 0}
.controls{display:flex;flex-wrap:wrap;gap:10px;align-items:center;margin:6px 0;
 font-size:.92em}
.controls input[type=range]{flex:1;min-width:200px}
.controls button{min-width:6em}
.readout{font-family:ui-monospace,monospace;font-size:.85em;white-space:pre}
.row{display:flex;flex-wrap:wrap;gap:8px}
.cell{flex:1 1 560px;min-width:420px}
.plane{height:560px}
table.info{border-collapse:collapse;font-size:.85em}
table.info td,table.info th{border-bottom:1px solid #ddd;padding:2px 8px;text-align:left}
#preview{position:absolute;left:0;top:0;right:0;min-height:100%;background:#fff;z-index:10;
 padding:8px 14px}
#preview canvas{border:1px solid #eee}
"""

PREVIEW = r"""
"use strict";
(function () {
  const T0 = performance.now();
  const box = document.getElementById("preview");
  let D = null;
  try { D = JSON.parse(document.getElementById("wmrsim-data").textContent); }
  catch (err) { box.textContent = "viewer error: the page's data cannot be read: " + err; return; }
  window.wmrsimParsed = D;
  function dec(a) {
    if (a === null || a === undefined) return null;
    if (Array.isArray(a)) return a;
    const s = atob(a.b64), n = s.length, buf = new ArrayBuffer(n), u8 = new Uint8Array(buf);
    for (let i = 0; i < n; i++) u8[i] = s.charCodeAt(i);
    const T = {f8: Float64Array, f4: Float32Array, i4: Int32Array}[a.dtype];
    return new T(buf);
  }
  window.wmrsimDecode = dec;              // the viewer script decodes with it too
  const h = document.createElement("h1"); h.textContent = D.title || "wmrsim"; box.appendChild(h);
  const msg = document.createElement("div"); msg.className = "notes"; msg.id = "preview-note";
  msg.textContent = "the paths; the interactive plots are loading…"; box.appendChild(msg);
  // polylines [xs, ys, colour] in world coordinates
  const lines = [];
  try {
    if (D.kind === "run") {
      const col = k => dec(D.cols[k]);
      if (D.ref) lines.push([col(D.ref.x), col(D.ref.y), "#2ca02c"]);
      (D.trails || []).forEach(tl => lines.push([col(tl.x), col(tl.y), "#1f77b4"]));
      if (D.planned) lines.push([D.planned.x, D.planned.y, "#7f7f7f"]);
    } else {
      const px = dec(D.px), py = dec(D.py), ntp = dec(D.tp).length;
      for (let i = 0; i < D.kept; i++)
        lines.push([px.subarray(i * ntp, (i + 1) * ntp), py.subarray(i * ntp, (i + 1) * ntp),
                    "rgba(31,119,180,0.35)"]);
    }
  } catch (err) { lines.length = 0; }
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [xs, ys] of lines) for (let i = 0; i < xs.length; i++) {
    const x = xs[i], y = ys[i];
    if (x === null || y === null || !Number.isFinite(x) || !Number.isFinite(y)) continue;
    x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  if (Number.isFinite(x0)) {
    const W = 560, H = 560, pad = 20, cv = document.createElement("canvas");
    cv.width = W; cv.height = H; cv.id = "preview-canvas"; box.appendChild(cv);
    const g = cv.getContext("2d"), span = Math.max(x1 - x0, y1 - y0, 1e-9);
    const k = (W - 2 * pad) / span, cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    g.lineWidth = 1.5;
    for (const [xs, ys, c] of lines) {
      g.strokeStyle = c; g.beginPath(); let pen = false;
      for (let i = 0; i < xs.length; i++) {
        const x = xs[i], y = ys[i];
        if (x === null || y === null || !Number.isFinite(x) || !Number.isFinite(y)) {
          pen = false; continue;
        }
        const u = W / 2 + (x - cx) * k, v = H / 2 - (y - cy) * k;
        if (pen) g.lineTo(u, v); else g.moveTo(u, v);
        pen = true;
      }
      g.stroke();
    }
  }
  window.wmrsimPreview = {start_ms: T0, drawn_ms: performance.now()};
  function failed(text) { msg.textContent = text; msg.style.color = "#b00020"; }
  function load() {
    window.wmrsimPreview.painted_ms = performance.now();
    const src = document.getElementById("wmrsim-plotly"), sc = document.createElement("script");
    const url = src.getAttribute("data-src");
    if (url) {
      sc.src = url;
      sc.onload = () => window.wmrsimMain();
      sc.onerror = () => failed("plotly's JavaScript was not found at " + url + " (the pages " +
        "of this folder share one copy: keep the page beside it)");
      document.head.appendChild(sc);
    } else {
      sc.textContent = src.textContent;
      document.head.appendChild(sc);
      window.wmrsimMain();
    }
  }
  // the preview painted first: plotly (≈ 5 MB of script, the block after this one, read
  // whole only once the document is parsed) is compiled only after that frame (or after
  // 200 ms where no frame comes: a page not shown, e.g. a hidden tab)
  function afterPaint() {
    let started = false;
    const go = () => { if (!started) { started = true; load(); } };
    requestAnimationFrame(() => setTimeout(go, 0));
    setTimeout(go, 200);
  }
  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", afterPaint);
  } else {
    afterPaint();
  }
})();
"""

SCRIPT = r"""
"use strict";
window.wmrsimMain = function () {
  const T0 = performance.now();
  const D = window.wmrsimParsed || JSON.parse(document.getElementById("wmrsim-data").textContent);
  const W = window.wmrsim = {data: D, ready: false, frame: 0,
                             timing: {script_start_ms: T0, parsed_ms: performance.now()}};
  if (window.wmrsimPreview) W.timing.preview_ms = window.wmrsimPreview.drawn_ms;
  function unveil() { const p = document.getElementById("preview"); if (p) p.remove(); }
  function done() { W.timing.ready_ms = performance.now(); W.ready = true; }
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                   "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  const CONFIG = {responsive: true, displaylogo: false};

  const dec = window.wmrsimDecode;       // the preview's decoder (base64 → typed array)
  function plain(ta, step, upto) {  // typed array -> Array (NaN, inf -> null: gaps)
    step = step || 1;
    const end = upto === undefined ? ta.length : Math.min(upto, ta.length);
    const out = [];
    for (let i = 0; i < end; i += step) {
      const v = ta[i]; out.push(Number.isFinite(v) ? v : null);
    }
    return out;
  }
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in (attrs || {})) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function fmt(v, d) { return Number.isFinite(v) ? v.toPrecision(d || 5) : String(v); }
  function header(app) {
    app.appendChild(el("h1", {}, D.title));
    if (D.kind === "run") {
      app.appendChild(el("div", {class: "status " + D.status},
                         D.model + ": " + D.status + (D.message ? " — " + D.message : "")));
    }
    for (const n of (D.notes || [])) app.appendChild(el("div", {class: "notes"}, n));
  }
  function speedSelect() {
    const sel = el("select", {id: "speed", title: "playback speed (simulated s per s)"});
    for (const s of [0.1, 0.25, 0.5, 1, 2, 5, 10, 50]) {
      const o = el("option", {value: String(s)}, s + "×");
      if (s === 1) o.selected = true;
      sel.appendChild(o);
    }
    return sel;
  }
  // stacked panels, one per unit group, sharing the time axis, with a cursor line
  function timeFigure(groups, seriesOf, height) {
    const n = groups.length, gap = 0.04, h = (1 - gap * (n - 1)) / Math.max(n, 1);
    const traces = [], layout = {
      margin: {l: 60, r: 170, t: 30, b: 40}, height: height || Math.max(280, 170 * n + 80),
      xaxis: {title: {text: "t [s]"}, anchor: "y" + (n > 1 ? n : "")},
      shapes: [cursorShape(0)], hovermode: "x unified"};
    groups.forEach((g, k) => {
      const top = 1 - k * (h + gap), ax = k ? "yaxis" + (k + 1) : "yaxis";
      layout[ax] = {domain: [Math.max(0, top - h), top], title: {text: g.title},
                    anchor: "x"};
      const lg = k ? "legend" + (k + 1) : "legend";
      layout[lg] = {y: top, yanchor: "top", x: 1.01, xanchor: "left", font: {size: 11}};
      g.names.forEach((nm, j) => {
        const s = seriesOf(nm);
        traces.push({x: s[0], y: s[1], mode: "lines", name: nm, yaxis: k ? "y" + (k + 1) : "y",
                     legend: lg, line: {color: PALETTE[j % PALETTE.length], width: 1.4}});
      });
    });
    return [traces, layout];
  }
  const cursorShape = t => ({type: "line", xref: "x", yref: "paper", x0: t, x1: t, y0: 0,
                             y1: 1, line: {color: "#d62728", width: 1.5}});
  // the whole shapes array replaced: ~30x faster in plotly than editing shapes[0].x0
  function cursorAt(div, t) {
    if (div && div.layout) Plotly.relayout(div, {shapes: [cursorShape(t)]});
  }
  function player(controls, count, timeOf, setFrame, getFrame) {
    const nFrames0 = count();
    const btn = el("button", {id: "play"}, "▶ play");
    const slider = el("input", {id: "slider", type: "range", min: "0",
                                max: String(Math.max(nFrames0 - 1, 0)), step: "1", value: "0"});
    const speed = speedSelect();
    const label = el("span", {id: "time", class: "readout"});
    controls.append(btn, slider, el("span", {}, "speed"), speed, label);
    let playing = false, last = null, simT = 0;
    function tick(ts) {
      if (!playing) return;
      if (last === null) last = ts;
      simT += (ts - last) / 1000 * parseFloat(speed.value);
      last = ts;
      const nFrames = count();
      let i = getFrame();
      while (i < nFrames - 1 && timeOf(i + 1) <= simT) i++;
      if (i !== getFrame()) setFrame(i);
      if (i >= nFrames - 1) { stop(); return; }
      requestAnimationFrame(tick);
    }
    function stop() { playing = false; btn.textContent = "▶ play"; }
    btn.addEventListener("click", () => {
      if (playing) { stop(); return; }
      if (getFrame() >= count() - 1) setFrame(0);
      playing = true; last = null; simT = timeOf(getFrame()); btn.textContent = "❚❚ pause";
      requestAnimationFrame(tick);
    });
    slider.addEventListener("input", () => { stop(); setFrame(parseInt(slider.value, 10)); });
    return {slider: slider, label: label, stop: stop};
  }
  function nearest(times, n, tq) {
    let best = 0, bd = Infinity;
    for (let i = 0; i < n; i++) {
      const d = Math.abs(times(i) - tq);
      if (d < bd) { bd = d; best = i; }
    }
    return best;
  }

  // ---------------------------------------------------------------- one run
  function runPage() {
    const app = document.getElementById("app");
    header(app);
    const t = dec(D.t), frames = dec(D.frames), nf = frames.length, cols = {};
    for (const k in D.cols) cols[k] = dec(D.cols[k]);
    const layers = D.layers.map(l => Object.assign({}, l, {X: dec(l.x), Y: dec(l.y)}));
    const pose = D.pose;
    const controls = el("div", {class: "controls"});
    app.appendChild(controls);
    const row = el("div", {class: "row"}), c1 = el("div", {class: "cell"}),
          c2 = el("div", {class: "cell"});
    const plane = el("div", {id: "plane", class: "plane"}), plots = el("div", {id: "plots"});
    c1.appendChild(plane); c2.appendChild(plots); row.append(c1, c2); app.appendChild(row);
    const readout = el("div", {id: "readout", class: "readout"});
    c1.appendChild(readout);

    const tr = [];
    if (D.planned) tr.push({x: D.planned.x, y: D.planned.y, mode: "lines+markers",
                            name: "planned path", line: {color: "#7f7f7f", dash: "dot"},
                            marker: {size: 4, color: "#7f7f7f"}});
    if (D.ref) tr.push({x: plain(cols[D.ref.x]), y: plain(cols[D.ref.y]), mode: "lines",
                        name: "reference", line: {color: "#2ca02c", dash: "dash", width: 1.5}});
    for (const tl of D.trails) tr.push({x: plain(cols[tl.x]), y: plain(cols[tl.y]),
                                        mode: "lines", name: tl.name + " (whole run)",
                                        line: {color: "#c8c8c8", width: 1}, hoverinfo: "skip",
                                        showlegend: tl === D.trails[0]});
    const trailStart = tr.length;
    D.trails.forEach((tl, k) => tr.push({x: [], y: [], mode: "lines", name: tl.name,
                                         line: {color: PALETTE[k % 10], width: 2}}));
    const layerStart = tr.length;
    layers.forEach(l => tr.push({x: [], y: [], mode: "lines", name: l.name,
                                 fill: l.fill ? "toself" : "none", fillcolor: l.fill || undefined,
                                 line: {color: l.line, width: l.width}, hoverinfo: "skip"}));
    const markerIdx = tr.length;
    tr.push({x: [], y: [], mode: "markers", name: "P (reference point)", uid: "pose",
             marker: {color: "#000", size: 6}});
    let refIdx = -1;
    if (D.ref) {
      refIdx = tr.length;
      tr.push({x: [], y: [], mode: "markers", name: "reference now",
               marker: {color: "#2ca02c", size: 10, symbol: "x"}});
    }
    const e = D.extent;
    const planeLayout = {
      xaxis: {range: [e[0], e[1]], title: {text: "x [m]"}, zeroline: false},
      yaxis: {range: [e[2], e[3]], title: {text: "y [m]"}, scaleanchor: "x", scaleratio: 1,
              zeroline: false},
      margin: {l: 55, r: 10, t: 30, b: 40}, legend: {orientation: "h", y: -0.12},
      uirevision: "keep", hovermode: "closest"};
    let stride = D.stride;
    const groups = D.groups.filter(g => g.names.length);
    function seriesOf(nm) { return [plain(t, stride), plain(cols[nm], stride)]; }
    const [ttr, tlay] = timeFigure(groups, seriesOf);

    let ctl = null;
    function trailSlice(col, r) {
      const step = Math.max(1, Math.ceil((r + 1) / 3000)), out = plain(col, step, r + 1);
      if (r % step) out.push(Number.isFinite(col[r]) ? col[r] : null);
      return out;
    }
    function setFrame(i) {
      if (!nf) return;                       // no sample with a finite pose: nothing to move
      i = Math.max(0, Math.min(nf - 1, i | 0));
      W.frame = i;
      const r = frames[i], tt = t[r], xs = [], ys = [], ids = [];
      D.trails.forEach((tl, k) => {
        xs.push(trailSlice(cols[tl.x], r)); ys.push(trailSlice(cols[tl.y], r));
        ids.push(trailStart + k);
      });
      layers.forEach((l, k) => {
        xs.push(plain(l.X.subarray(i * l.m, (i + 1) * l.m)));
        ys.push(plain(l.Y.subarray(i * l.m, (i + 1) * l.m)));
        ids.push(layerStart + k);
      });
      if (pose) { xs.push([cols[pose[0]][r]]); ys.push([cols[pose[1]][r]]); ids.push(markerIdx); }
      if (refIdx >= 0) {
        xs.push([cols[D.ref.x][r]]); ys.push([cols[D.ref.y][r]]); ids.push(refIdx);
      }
      Plotly.restyle(plane, {x: xs, y: ys}, ids);
      cursorAt(plots, tt);
      if (ctl) {
        ctl.slider.value = String(i);
        ctl.label.textContent = "t = " + tt.toFixed(3) + " s  (frame " + (i + 1) + "/" + nf + ")";
      }
      if (pose) {
        let s = pose.map(p => p + " = " + fmt(cols[p][r], 6)).join("   ");
        if (D.ref) s += "\nref: " + ["x", "y", "theta"].filter(k => D.ref[k])
          .map(k => D.ref[k] + " = " + fmt(cols[D.ref[k]][r], 6)).join("   ");
        readout.textContent = s;
      }
    }
    ctl = player(controls, () => nf, i => t[frames[i]], setFrame, () => W.frame);
    if (D.full && stride > 1) {
      const b = el("button", {id: "full", title: "draw every stored sample"},
                   "full resolution");
      b.addEventListener("click", () => {
        stride = 1;
        const xs = [], ys = [];
        groups.forEach(g => g.names.forEach(nm => {
          const s = seriesOf(nm); xs.push(s[0]); ys.push(s[1]);
        }));
        Plotly.restyle(plots, {x: xs, y: ys});
        b.disabled = true; b.textContent = "full resolution (shown)";
      });
      controls.appendChild(b);
    } else if (!D.full) {
      controls.appendChild(el("span", {class: "notes"},
        "time plots: " + t.length + " of " + D.n + " samples; all of them: "));
      if (D.csv) controls.appendChild(el("a", {href: D.csv, id: "full"}, D.csv));
    }
    W.setFrame = setFrame;
    W.time = () => (nf ? t[frames[W.frame]] : null);
    W.frames = nf;
    W.timing.built_ms = performance.now();
    Plotly.newPlot(plane, tr, planeLayout, CONFIG).then(() => {
      W.timing.plane_ms = performance.now();
      unveil();
      return Plotly.newPlot(plots, ttr, tlay, CONFIG);
    }).then(() => {
      W.timing.plots_ms = performance.now();
      setFrame(0);
      W.timing.shown_ms = performance.now();
      plots.on("plotly_click", ev => {
        if (ev.points && ev.points.length) {
          ctl.stop(); setFrame(nearest(i => t[frames[i]], nf, ev.points[0].x));
        }
      });
      done();
    });
  }

  // ---------------------------------------------------------------- a sweep
  function sweepPage() {
    const app = document.getElementById("app");
    header(app);
    const N = D.n_robots, K = D.kept;
    const tp = dec(D.tp), px = dec(D.px), py = dec(D.py), ntp = tp.length;
    const ts = dec(D.ts), series = dec(D.series), nts = ts.length, nc = D.names.length;
    const finals = dec(D.finals), nfc = D.final_columns.length;
    const samples = dec(D.samples), ns = D.sample_names.length;
    const tEnd = dec(D.t_end);
    const counts = {};
    D.status.forEach(s => { counts[s] = (counts[s] || 0) + 1; });
    const NA = D.n_all || N;
    app.appendChild(el("div", {class: "status"}, NA + " robots" +
      (NA > N ? " (the first " + N + " shown)" : "") + ": " +
      Object.keys(counts).map(k => counts[k] + " " + k).join(", ") + "; " + K +
      " kept (paths and time plots). Click a path or a final position to see that robot's run."));
    const r1 = el("div", {class: "row"}), r2 = el("div", {class: "row"}),
          r3 = el("div", {class: "row"});
    const paths = el("div", {id: "paths", class: "cell plane"}),
          fin = el("div", {id: "finals", class: "cell plane"});
    const fan = el("div", {id: "fan", class: "cell"}),
          hist = el("div", {id: "hist", class: "cell"});
    const sel = el("div", {class: "cell"}),
          rplots = el("div", {id: "robot-plots", class: "cell"});
    r1.append(paths, fin); r2.append(fan, hist); r3.append(sel, rplots);
    app.append(r1, r2);
    const selHead = el("h1", {id: "selected"}, "");
    const controls = el("div", {class: "controls"});
    const info = el("div", {id: "robot-info"});
    const rplane = el("div", {id: "robot-plane", style: "height:420px"});
    sel.append(selHead, controls, info, rplane);
    app.appendChild(r3);

    // paths of the kept robots: one trace, robots separated by gaps; hover = its parameters
    const ax = [], ay = [], cd = [], tx = [];
    for (let i = 0; i < K; i++) {
      for (let j = 0; j < ntp; j++) {
        const x = px[i * ntp + j], y = py[i * ntp + j];
        if (!(Number.isFinite(x) && Number.isFinite(y))) continue;
        ax.push(x); ay.push(y); cd.push(i); tx.push(D.labels[i]);
      }
      ax.push(null); ay.push(null); cd.push(i); tx.push("");
    }
    const bandOf = p => dec(D.bands[p].v);
    const bx = bandOf(D.pose[0]), by = bandOf(D.pose[1]), nq = D.bands[D.pose[0]].q.length;
    const med = b => plain(b.subarray(2 * ntp, 3 * ntp));
    const pathTraces = [
      {x: ax, y: ay, customdata: cd, text: tx, mode: "lines", name: K + " kept paths",
       line: {color: "#1f77b4", width: 0.8}, opacity: 0.35,
       hovertemplate: "%{text}<extra></extra>"},
      {x: med(bx), y: med(by), mode: "lines", name: "median path (of running kept robots)",
       line: {color: "#000", width: 1.5}, hoverinfo: "skip"},
      {x: [], y: [], mode: "lines", name: "selected robot", line: {color: "#d62728", width: 2.5},
       hoverinfo: "skip"}];
    if (D.ref) pathTraces.push({x: D.ref.x, y: D.ref.y, mode: "lines", name: D.ref.name,
                                line: {color: "#2ca02c", dash: "dash", width: 1.5},
                                hoverinfo: "skip"});
    // the selected robot moves in a plane of its own (a restyle of the big paths plot
    // would redraw every kept path at each frame)
    const bodyTraces = () => (D.body || []).map(b => ({x: [], y: [], mode: "lines",
      fill: "toself", fillcolor: b.fill, line: {color: b.line, width: 1}, name: b.name,
      showlegend: false, hoverinfo: "skip"}));
    const planeLay = (xt, yt) => ({
      xaxis: {title: {text: xt}, zeroline: false},
      yaxis: {title: {text: yt}, scaleanchor: "x", scaleratio: 1, zeroline: false},
      margin: {l: 55, r: 10, t: 30, b: 40}, legend: {orientation: "h", y: -0.12},
      hovermode: "closest", uirevision: "keep"});
    const u0 = D.units[D.pidx[0]] || "m";
    const lp = planeLay(D.pose[0] + " [" + u0 + "]", D.pose[1] + " [" + u0 + "]");
    lp.title = {text: "paths (hover: a robot's sampled values)", font: {size: 13}};

    // final positions of all robots, by status, with the covariance ellipses
    const finTraces = [];
    const colors = {success: "#1f77b4", event: "#d62728", failed: "#7f7f7f"};
    for (const s of ["success", "event", "failed"]) {
      const fx = [], fy = [], fc = [], ft = [];
      for (let i = 0; i < N; i++) {
        if (D.status[i] !== s) continue;
        const x = finals[i * nfc], y = finals[i * nfc + 1];
        if (!(Number.isFinite(x) && Number.isFinite(y))) continue;
        fx.push(x); fy.push(y); fc.push(i); ft.push(D.labels[i]);
      }
      if (fx.length) finTraces.push({x: fx, y: fy, customdata: fc, text: ft, mode: "markers",
        type: "scatter", name: s + " (n = " + fx.length + ")",
        marker: {size: 5, color: colors[s], opacity: 0.55},
        hovertemplate: "%{text}<extra></extra>"});
    }
    for (const e of D.ellipses) finTraces.push({x: e.x, y: e.y, mode: "lines",
      name: e.k + "σ", line: {color: "#000", width: 1, dash: ["solid", "dash", "dot"][e.k - 1]},
      hoverinfo: "skip"});
    if (D.mean) finTraces.push({x: [D.mean[0]], y: [D.mean[1]], mode: "markers", name: "mean",
      marker: {symbol: "cross", size: 11, color: "#d62728"}, hoverinfo: "skip"});
    const finSelIdx = finTraces.length;
    finTraces.push({x: [], y: [], mode: "markers", name: "selected robot",
      marker: {symbol: "circle-open", size: 16, color: "#d62728", line: {width: 2.5}}});
    const lf = planeLay("final " + D.pose[0] + " [" + u0 + "]",
                        "final " + D.pose[1] + " [" + u0 + "]");
    lf.title = {text: "final positions of " + N + " robots (ellipses: covariance of those that " +
                "did not fail)", font: {size: 13}};

    // percentile bands of x(t), y(t) over the running kept robots
    const fanTr = [], lfan = {
      margin: {l: 60, r: 10, t: 30, b: 40}, height: 480, hovermode: "x",
      title: {text: "percentile bands (5–95 %, 25–75 %, median) of the kept robots still running",
              font: {size: 13}},
      xaxis: {title: {text: "t [s]"}, anchor: "y2"},
      yaxis: {domain: [0.54, 1], title: {text: D.pose[0] + " [" + u0 + "]"}},
      yaxis2: {domain: [0, 0.46], title: {text: D.pose[1] + " [" + u0 + "]"}},
      legend: {orientation: "h", y: -0.15}, shapes: [cursorShape(0)]};
    const tpl = plain(tp);
    [[bx, "y"], [by, "y2"]].forEach(([b, yax], k) => {
      const q = j => plain(b.subarray(j * ntp, (j + 1) * ntp));
      [[0, 4, 0.2, "5–95 %"], [1, 3, 0.35, "25–75 %"]].forEach(([lo, hi, op, nm]) => {
        fanTr.push({x: tpl, y: q(lo), yaxis: yax, mode: "lines", line: {width: 0},
                    showlegend: false, hoverinfo: "skip"});
        fanTr.push({x: tpl, y: q(hi), yaxis: yax, mode: "lines", line: {width: 0},
                    fill: "tonexty", fillcolor: "rgba(31,119,180," + op + ")", name: nm,
                    showlegend: k === 0, hoverinfo: "skip"});
      });
      fanTr.push({x: tpl, y: q(2), yaxis: yax, mode: "lines", line: {color: "#1f77b4"},
                  name: "median", showlegend: k === 0});
    });
    const fanSel = fanTr.length;
    fanTr.push({x: [], y: [], yaxis: "y", mode: "lines", name: "selected robot",
                line: {color: "#d62728", width: 2}});
    fanTr.push({x: [], y: [], yaxis: "y2", mode: "lines", showlegend: false,
                line: {color: "#d62728", width: 2}});

    // histograms: final values (robots that did not fail) and sampled values (all)
    const hcols = [], br = u => (u ? " [" + u + "]" : ""), sp = u => (u ? " " + u : "");
    for (let j = 0; j < nfc; j++) {
      const v = [];
      for (let i = 0; i < N; i++) {
        const f = finals[i * nfc + j];
        if (D.status[i] !== "failed" && Number.isFinite(f)) v.push(f);
      }
      hcols.push(["final " + D.final_columns[j] + br(D.final_units[j]), v]);
    }
    for (let j = 0; j < ns; j++) {
      const v = [];
      for (let i = 0; i < N; i++) {
        const f = samples[i * ns + j];
        if (Number.isFinite(f)) v.push(f);
      }
      hcols.push(["sampled " + D.sample_names[j] + br(D.sample_units[j]), v]);
    }
    // one histogram at a time, chosen in a menu (one pair of axes: light, however many
    // quantities a sweep has); the selected robot's value is marked
    const hsel = el("select", {id: "hist-choice", title: "the quantity to histogram"});
    hcols.forEach(([nm], k) => hsel.appendChild(el("option", {value: String(k)}, nm)));
    const hplot = el("div", {id: "hist-plot"});
    hist.append(el("span", {class: "notes"}, "histogram of "), hsel, hplot);
    function histFigure(k) {
      const [nm, v] = hcols[k] || ["(nothing sampled)", []];
      const shapes = [];
      if (cur >= 0 && k < nfc + ns) {
        const x = k < nfc ? finals[cur * nfc + k] : samples[cur * ns + (k - nfc)];
        if (Number.isFinite(x)) shapes.push({type: "line", xref: "x", yref: "paper", x0: x,
          x1: x, y0: 0, y1: 1, line: {color: "#d62728", width: 2}});
      }
      return [[{type: "histogram", x: v, name: nm, hovertemplate: "%{y} robots<extra></extra>",
                marker: {color: k < nfc ? "#1f77b4" : "#ff7f0e"}}],
              {height: 420, margin: {l: 55, r: 10, t: 10, b: 45}, showlegend: false,
               xaxis: {title: {text: nm}}, yaxis: {title: {text: "robots"}}, shapes: shapes}];
    }
    const drawHist = () => Plotly.react(hplot, ...histFigure(parseInt(hsel.value || "0", 10)),
                                        CONFIG);
    hsel.addEventListener("change", drawHist);

    // the selected robot
    const groups = [];
    {
      const byUnit = {};
      D.names.forEach((nm, j) => {
        const u = D.units[j] || "";
        if (!(u in byUnit)) {
          byUnit[u] = {title: u ? "[" + u + "]" : "", names: []};
          groups.push(byUnit[u]);
        }
        byUnit[u].names.push(nm);
      });
    }
    let cur = -1, ctl = null, rframes = [];
    function seriesAt(i, j, c) { return series[(i * nts + j) * nc + c]; }
    function setFrame(j) {
      if (cur < 0 || cur >= K || !rframes.length) return;
      j = Math.max(0, Math.min(rframes.length - 1, j | 0));
      W.frame = j;
      const s = rframes[j], x = seriesAt(cur, s, D.pidx[0]), y = seriesAt(cur, s, D.pidx[1]);
      const th = D.theta === null ? 0 : seriesAt(cur, s, D.theta);
      const c = Math.cos(th), sn = Math.sin(th), xs = [], ys = [], ids = [];
      (D.body || []).forEach((b, k) => {
        xs.push(b.x.map((u, q) => x + c * u - sn * b.y[q]));
        ys.push(b.x.map((u, q) => y + sn * u + c * b.y[q]));
        ids.push(k + 1);
      });
      xs.push([x]); ys.push([y]); ids.push(ids.length + 1);
      Plotly.restyle(rplane, {x: xs, y: ys}, ids);
      cursorAt(rplots, ts[s]); cursorAt(fan, ts[s]);
      ctl.slider.value = String(j);
      ctl.label.textContent = "t = " + ts[s].toFixed(3) + " s   " + D.pose[0] + " = " +
        fmt(x, 6) + "   " + D.pose[1] + " = " + fmt(y, 6) +
        (D.theta === null ? "" : "   " + D.names[D.theta] + " = " + fmt(th, 6));
    }
    function select(i) {
      i = Math.max(0, Math.min(N - 1, i | 0));
      cur = i; W.selected = i;
      selHead.textContent = "robot " + i;
      const rows = [["status", D.status[i] + (D.event[i] ? " (" + D.event[i] + ")" : "")],
                    ["end time", fmt(tEnd[i], 6) + " s"]];
      for (let j = 0; j < ns; j++) {
        rows.push(["sampled " + D.sample_names[j],
                   fmt(samples[i * ns + j], 6) + sp(D.sample_units[j])]);
      }
      for (let j = 0; j < nfc; j++) {
        rows.push(["final " + D.final_columns[j],
                   fmt(finals[i * nfc + j], 6) + sp(D.final_units[j])]);
      }
      const tab = el("table", {class: "info"});
      for (const [k, v] of rows) {
        const r = el("tr");
        r.append(el("th", {}, k), el("td", {}, v));
        tab.appendChild(r);
      }
      info.replaceChildren(tab);
      const fx = finals[i * nfc], fy = finals[i * nfc + 1];
      Plotly.restyle(fin, {x: [[fx]], y: [[fy]]}, [finSelIdx]);
      drawHist();
      if (i >= K) {
        info.appendChild(el("p", {class: "notes"}, "This robot's trajectory was not kept (the " +
          "sweep keeps the first " + K + "; raise sweep.keep to see more)."));
        Plotly.restyle(paths, {x: [[]], y: [[]]}, [2]);
        Plotly.restyle(fan, {x: [[], []], y: [[], []]}, [fanSel, fanSel + 1]);
        Plotly.purge(rplots); Plotly.purge(rplane); controls.style.visibility = "hidden";
        return;
      }
      controls.style.visibility = "visible";
      Plotly.restyle(paths, {x: [plain(px.subarray(i * ntp, (i + 1) * ntp))],
                             y: [plain(py.subarray(i * ntp, (i + 1) * ntp))]}, [2]);
      const col = c => {
        const o = [];
        for (let j = 0; j < nts; j++) {
          const v = seriesAt(i, j, c);
          o.push(Number.isFinite(v) ? v : null);
        }
        return o;
      };
      Plotly.restyle(fan, {x: [plain(ts), plain(ts)], y: [col(D.pidx[0]), col(D.pidx[1])]},
                     [fanSel, fanSel + 1]);
      rframes = [];
      for (let j = 0; j < nts; j++) if (Number.isFinite(seriesAt(i, j, D.pidx[0]))) rframes.push(j);
      const [rt, rl] = timeFigure(groups, nm => [plain(ts), col(D.names.indexOf(nm))]);
      ctl.slider.max = String(Math.max(rframes.length - 1, 0));
      ctl.stop();
      const rp = [{x: col(D.pidx[0]), y: col(D.pidx[1]), mode: "lines", name: "robot " + i,
                   line: {color: "#d62728", width: 1.5}, hoverinfo: "skip"}]
        .concat(bodyTraces(),
                [{x: [], y: [], mode: "markers", name: "P", marker: {color: "#000", size: 6}}]);
      const rpl = planeLay(D.pose[0] + " [" + u0 + "]", D.pose[1] + " [" + u0 + "]");
      rpl.showlegend = false;
      rpl.title = {text: "robot " + i + (D.body ? " (drawn at zero steering)" : ""),
                   font: {size: 13}};
      return Promise.all([Plotly.react(rplots, rt, rl, CONFIG),
                          Plotly.react(rplane, rp, rpl, CONFIG)]).then(() => setFrame(0));
    }
    ctl = player(controls, () => rframes.length, j => ts[rframes[j]], j => setFrame(j),
                 () => W.frame);
    W.select = select; W.setFrame = setFrame;
    // drawn in steps, yielding to the browser between them: the paths and the final
    // positions (the top of the page) are painted before the rest is built
    const mark = k => { W.timing[k] = performance.now(); };
    const yieldToBrowser = () => new Promise(r => setTimeout(r, 0));
    mark("built_ms");
    Plotly.newPlot(paths, pathTraces, lp, CONFIG)
      .then(() => {
        mark("paths_ms"); unveil(); return Plotly.newPlot(fin, finTraces, lf, CONFIG);
      })
      .then(() => { mark("shown_ms"); return yieldToBrowser(); })
      .then(() => Plotly.newPlot(fan, fanTr, lfan, CONFIG))
      .then(() => { mark("fan_ms"); return yieldToBrowser(); })
      .then(drawHist)
      .then(() => { mark("hist_ms"); return yieldToBrowser(); })
      .then(() => {
        const pick = ev => {
          const p = ev.points && ev.points[0];
          if (p && p.customdata !== undefined && p.customdata !== null) select(p.customdata);
        };
        paths.on("plotly_click", pick); fin.on("plotly_click", pick);
        // no robot selected until a click: its panel is built on demand
        selHead.textContent = "click a path or a final position to see that robot's run";
        controls.style.visibility = "hidden";
      }).then(done);
  }

  try {
    if (D.kind === "run") runPage(); else sweepPage();
  } catch (err) {
    unveil();
    document.getElementById("app").appendChild(el("pre", {}, "viewer error: " + err));
    throw err;
  }
};
"""
