// Interactive QFT loop shaping (trilayer.runtime.qft.shaping_page). Plain JS + SVG, no libraries.
// The controller is evaluated exactly as trilayer.runtime.qft.Controller does: a product, in element
// order, of Bode-form factors (Gain k; Integrator 1/s^n; Differentiator s^n; RealZero 1 + s/omega;
// RealPole its reciprocal; ComplexZero 1 + 2 zeta s/omega_n + (s/omega_n)^2; ComplexPole its reciprocal).
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("shaping-data").textContent);
  const SVGNS = "http://www.w3.org/2000/svg";

  function f64(b64) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float64Array(bytes.buffer);
  }
  const W = f64(D.omega), nW = W.length;
  const P0r = f64(D.nominal.re), P0i = f64(D.nominal.im);
  const nM = D.plants.n, Pr = f64(D.plants.re), Pi = f64(D.plants.im);  // member-major (n_members, n_omega)
  const WD = f64(D.design.omega), nD = WD.length;
  const P0dr = f64(D.design.nominal.re), P0di = f64(D.design.nominal.im);
  const PH = f64(D.phases);
  const BOUNDS = D.bounds.map(function (b) { return { omega: b.omega, spec: b.spec, nint: b.nint, iv: f64(b.iv), curves: b.curves }; });
  const FUNCS = D.functions.map(function (f) {
    return { key: f.key, formula: f.formula, unit: f.unit, labels: f.labels,
      limits: f.limits.map(function (l) { return { label: l.label, db: f64(l.db) }; }),
      coef: f.coefficients ? ["a", "b", "c", "d"].map(function (n) {
        const c = f.coefficients[n]; return { rows: c.rows, re: f64(c.re), im: f64(c.im) };
      }) : null,
      Fr: f.prefilter ? f64(f.prefilter.re) : null, Fi: f.prefilter ? f64(f.prefilter.im) : null };
  });
  const PXD = D.pxPerDecade;
  const FIELDS = { Gain: ["k"], Integrator: ["count"], Differentiator: ["count"], RealZero: ["omega"], RealPole: ["omega"],
    ComplexZero: ["omega_n", "zeta"], ComplexPole: ["omega_n", "zeta"] };
  const clone = function (x) { return JSON.parse(JSON.stringify(x)); };
  let elements = clone(D.controller.elements);
  const initialElements = clone(elements);
  let selected = 0;
  const shown = new Set(D.shown);

  // ---- complex arithmetic on [re, im] pairs -------------------------------------------------
  function cmul(ar, ai, br, bi) { return [ar * br - ai * bi, ar * bi + ai * br]; }
  function cdiv(ar, ai, br, bi) {  // Smith's algorithm (as numpy's complex division)
    if (Math.abs(br) >= Math.abs(bi)) {
      const r = bi / br, den = br + bi * r;
      return [(ar + ai * r) / den, (ai - ar * r) / den];
    }
    const r = br / bi, den = br * r + bi;
    return [(ar * r + ai) / den, (ai * r - ar) / den];
  }
  function jpow(w, n) {  // (j w)^n
    const m = Math.pow(w, n);
    return [[m, 0], [0, m], [-m, 0], [0, -m]][n % 4];
  }
  // ---- the controller -------------------------------------------------------------------------
  function factor(e, w) {
    switch (e.type) {
      case "Gain": return [e.k, 0];
      case "Integrator": { const p = jpow(w, e.count); return cdiv(1, 0, p[0], p[1]); }
      case "Differentiator": return jpow(w, e.count);
      case "RealZero": return [1, w / e.omega];
      case "RealPole": return cdiv(1, 0, 1, w / e.omega);
      case "ComplexZero": { const x = w / e.omega_n; return [1 - x * x, 2 * e.zeta * x]; }
      case "ComplexPole": { const x = w / e.omega_n; return cdiv(1, 0, 1 - x * x, 2 * e.zeta * x); }
    }
    throw new Error("unknown element " + e.type);
  }
  function G(w) {
    let r = 1, i = 0;
    for (const e of elements) { const f = factor(e, w); const p = cmul(r, i, f[0], f[1]); r = p[0]; i = p[1]; }
    return [r, i];
  }
  function elementOmega(e) {
    if (e.type === "RealZero" || e.type === "RealPole") return Math.abs(e.omega);
    if (e.type === "ComplexZero" || e.type === "ComplexPole") return e.omega_n;
    return null;
  }
  function zerosPoles() {
    const z = [], p = [];
    let k = 1;
    for (const e of elements) {
      switch (e.type) {
        case "Gain": k *= e.k; break;
        case "Integrator": for (let n = 0; n < e.count; n++) p.push([0, 0]); break;
        case "Differentiator": for (let n = 0; n < e.count; n++) z.push([0, 0]); break;
        case "RealZero": z.push([-e.omega, 0]); k *= 1 / e.omega; break;
        case "RealPole": p.push([-e.omega, 0]); k *= e.omega; break;
        case "ComplexZero": case "ComplexPole": {
          const re = -e.zeta * e.omega_n, im = e.omega_n * Math.sqrt(1 - e.zeta * e.zeta);
          (e.type === "ComplexZero" ? z : p).push([re, im], [re, -im]);
          k *= e.type === "ComplexZero" ? Math.pow(e.omega_n, -2) : Math.pow(e.omega_n, 2);
          break;
        }
      }
    }
    return { zeros: z, poles: p, gain: k };
  }
  function controllerDocument() {
    const zp = zerosPoles();
    return { format: "trilayer.qft.Controller", elements: clone(elements), zeros: zp.zeros, poles: zp.poles, gain: zp.gain };
  }
  function pyNumber(x) { return Number.isInteger(x) && Math.abs(x) < 1e15 ? x.toFixed(1) : String(x); }
  function pyComplex(c) {
    if (c[1] === 0) return pyNumber(c[0]);
    return "complex(" + pyNumber(c[0]) + ", " + pyNumber(c[1]) + ")";
  }
  function pythonExpression() {
    const zp = zerosPoles();
    return "import control\nG = control.zpk([" + zp.zeros.map(pyComplex).join(", ") + "], [" +
      zp.poles.map(pyComplex).join(", ") + "], " + pyNumber(zp.gain) + ")";
  }

  // ---- frequency responses ----------------------------------------------------------------------
  let Lr = new Float64Array(nW), Li = new Float64Array(nW), Gr = new Float64Array(nW), Gi = new Float64Array(nW);
  let LDr = new Float64Array(nD), LDi = new Float64Array(nD);
  let violation = new Float64Array(nD);
  let envelopes = [];
  function computeLoop() {
    for (let k = 0; k < nW; k++) {
      const g = G(W[k]); Gr[k] = g[0]; Gi[k] = g[1];
      const l = cmul(g[0], g[1], P0r[k], P0i[k]); Lr[k] = l[0]; Li[k] = l[1];
    }
    for (let k = 0; k < nD; k++) {
      const g = G(WD[k]); const l = cmul(g[0], g[1], P0dr[k], P0di[k]); LDr[k] = l[0]; LDi[k] = l[1];
      violation[k] = violationDb(BOUNDS[k], phaseDeg(l[0], l[1]), 20 * Math.log10(Math.hypot(l[0], l[1])));
    }
  }
  function phaseDeg(re, im) { return Math.atan2(im, re) * 180 / Math.PI; }
  function wrap(p) { return (p >= -360 && p <= 0) ? p : (((p % 360) + 360) % 360) - 360; }
  // Bound.violation_db of a bound given by its intervals on the phase grid (no closed form): distance (dB)
  // to the nearest allowed magnitude; between two neighbouring grid phases the larger of the two distances;
  // the grid is extended by the wrap-around pair when that gap is no wider than the widest gap inside it.
  function violationDb(b, phase, mag) {
    if (!(Number.isFinite(phase) && Number.isFinite(mag))) return Infinity;  // |L0| = 0 or inf: no allowed point
    const n = PH.length, nint = b.nint;
    let grid = Array.from(PH), rows = [];
    for (let k = 0; k < n; k++) rows.push(k);
    if (n >= 2) {
      let widest = 0;
      for (let k = 1; k < n; k++) widest = Math.max(widest, PH[k] - PH[k - 1]);
      const gap = PH[0] + 360 - PH[n - 1];
      if (gap > 0 && gap <= widest * (1 + 1e-12)) { grid.push(PH[0] + 360); rows.push(0); }
    }
    function dist(k) {
      let best = Infinity;
      const base = rows[k] * nint * 2;
      for (let j = 0; j < nint; j++) {
        const lo = b.iv[base + 2 * j], hi = b.iv[base + 2 * j + 1];
        if (lo < hi) best = Math.min(best, Math.max(lo - mag, mag - hi, 0));
      }
      return best;
    }
    const q = wrap(phase);
    let out = Infinity;
    for (const shift of [0, 360]) {
      const x = q + shift, m = grid.length;
      if (x < grid[0] || x > grid[m - 1]) continue;
      let hi = 0;
      while (hi < m && grid[hi] < x) hi++;  // searchsorted(grid, x, "left")
      hi = Math.min(hi, m - 1);
      const lo = grid[hi] === x ? hi : Math.max(hi - 1, 0);
      out = Math.min(out, Math.max(dist(lo), dist(hi)));
    }
    return out;
  }
  function computeEnvelopes() {
    envelopes = FUNCS.map(function (f) {
      const mn = new Float64Array(nW).fill(Infinity), mx = new Float64Array(nW).fill(-Infinity);
      for (let i = 0; i < nM; i++) {
        const o = i * nW;
        for (let k = 0; k < nW; k++) {
          const pr = Pr[o + k], pi = Pi[o + k];
          const l = cmul(Gr[k], Gi[k], pr, pi);
          const s = cdiv(1, 0, 1 + l[0], l[1]);
          let v;
          switch (f.key) {
            case "T": v = cmul(l[0], l[1], s[0], s[1]); break;
            case "S": v = s; break;
            case "PS": v = cmul(pr, pi, s[0], s[1]); break;
            case "GS": v = cmul(Gr[k], Gi[k], s[0], s[1]); break;
            case "FT": { const t = cmul(l[0], l[1], s[0], s[1]); v = cmul(f.Fr[k], f.Fi[k], t[0], t[1]); break; }
            case "general": {  // |(A + B L)/(C + D L)|, coefficients per member or shared (one row)
              const c = f.coef.map(function (x) { const j = x.rows === 1 ? k : o + k; return [x.re[j], x.im[j]]; });
              const bl = cmul(c[1][0], c[1][1], l[0], l[1]), dl = cmul(c[3][0], c[3][1], l[0], l[1]);
              v = cdiv(c[0][0] + bl[0], c[0][1] + bl[1], c[2][0] + dl[0], c[2][1] + dl[1]);
              break;
            }
          }
          let a = Math.hypot(v[0], v[1]);
          if (Number.isNaN(a)) a = Infinity;  // 1 + L = 0 exactly
          if (a < mn[k]) mn[k] = a;
          if (a > mx[k]) mx[k] = a;
        }
      }
      return { key: f.key, min: mn, max: mx };
    });
  }

  // ---- drawing helpers -------------------------------------------------------------------------------
  function el(name, attrs, parent) {
    const e = document.createElementNS(SVGNS, name);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function text(parent, x, y, s, attrs) {
    const t = el("text", Object.assign({ x: x, y: y }, attrs || {}), parent);
    t.textContent = s;
    return t;
  }
  function fmt(x, digits) {
    if (!Number.isFinite(x)) return x > 0 ? "inf" : (x < 0 ? "-inf" : "nan");
    const a = Math.abs(x);
    if (a !== 0 && (a >= 1e5 || a < 1e-3)) return x.toExponential((digits || 4) - 1);
    return String(Number(x.toPrecision(digits || 4)));
  }
  function colour(k) {  // one colour per design frequency, by its place in log frequency
    const t = nD > 1 ? Math.log(WD[k] / WD[0]) / Math.log(WD[nD - 1] / WD[0]) : 0;
    return "hsl(" + Math.round(270 * (1 - t)) + ", 75%, 40%)";
  }

  // ---- the Nichols chart ---------------------------------------------------------------------------------
  const svg = document.getElementById("nichols");
  const SW = +svg.getAttribute("width"), SH = +svg.getAttribute("height");
  const M = { l: 62, r: 16, t: 14, b: 46 };
  const X0 = -360, X1 = 0;
  let Y0 = -60, Y1 = 60;
  const px = function (p) { return M.l + (p - X0) / (X1 - X0) * (SW - M.l - M.r); };
  const py = function (db) { return M.t + (Y1 - db) / (Y1 - Y0) * (SH - M.t - M.b); };
  function pxPerDb() { return (SH - M.t - M.b) / (Y1 - Y0); }
  const gStatic = el("g", {}, svg), gBounds = el("g", {}, svg), gLoop = el("g", {}, svg), gHandles = el("g", {}, svg);
  const clipId = "plotclip";
  el("rect", { x: M.l, y: M.t, width: SW - M.l - M.r, height: SH - M.t - M.b }, el("clipPath", { id: clipId }, el("defs", {}, svg)));
  gBounds.setAttribute("clip-path", "url(#" + clipId + ")");
  gLoop.setAttribute("clip-path", "url(#" + clipId + ")");

  function initialRange() {
    let lo = Infinity, hi = -Infinity;
    for (const k of shown) for (const c of BOUNDS[k].curves) for (const m of c.mag) { lo = Math.min(lo, m); hi = Math.max(hi, m); }
    for (let k = 0; k < nD; k++) { const m = 20 * Math.log10(Math.hypot(LDr[k], LDi[k])); if (Number.isFinite(m)) { lo = Math.min(lo, m); hi = Math.max(hi, m); } }
    if (!Number.isFinite(lo)) { lo = -40; hi = 40; }
    Y0 = Math.max(-120, Math.floor((lo - 10) / 10) * 10);
    Y1 = Math.min(120, Math.ceil((hi + 10) / 10) * 10);
    if (Y1 - Y0 < 20) { Y0 -= 10; Y1 += 10; }
  }
  function drawStatic() {
    gStatic.textContent = "";
    for (let p = X0; p <= X1; p += 30) {
      el("line", { x1: px(p), x2: px(p), y1: M.t, y2: SH - M.b, class: "grid" }, gStatic);
      text(gStatic, px(p), SH - M.b + 15, String(p), { "text-anchor": "middle" });
    }
    const step = (Y1 - Y0) > 120 ? 20 : 10;
    for (let d = Math.ceil(Y0 / step) * step; d <= Y1; d += step) {
      el("line", { x1: M.l, x2: SW - M.r, y1: py(d), y2: py(d), class: "grid" }, gStatic);
      text(gStatic, M.l - 6, py(d) + 4, String(d), { "text-anchor": "end" });
    }
    el("rect", { x: M.l, y: M.t, width: SW - M.l - M.r, height: SH - M.t - M.b, class: "axis" }, gStatic);
    text(gStatic, (M.l + SW - M.r) / 2, SH - 10, "open-loop phase \u2220L0 (deg)", { "text-anchor": "middle" });
    text(gStatic, 16, (M.t + SH - M.b) / 2, "open-loop magnitude |L0| (dB)",
      { "text-anchor": "middle", transform: "rotate(-90 16 " + (M.t + SH - M.b) / 2 + ")" });
    if (Y0 <= 0 && 0 <= Y1) {  // the critical point -1: phase -180 deg, 0 dB
      const cx = px(-180), cy = py(0);
      el("path", { d: "M" + (cx - 6) + "," + cy + "h12M" + cx + "," + (cy - 6) + "v12", stroke: "#d00", "stroke-width": 2 }, gStatic);
      text(gStatic, cx + 7, cy - 6, "\u22121", { fill: "#d00" });
    }
  }
  function drawBounds() {
    gBounds.textContent = "";
    let order = 0;
    const placed = [];
    for (const k of Array.from(shown).sort(function (a, b) { return a - b; })) {
      const col = colour(k);
      let best = null;
      for (const c of BOUNDS[k].curves) {
        let d = "";
        for (let i = 0; i < c.phase.length; i++) d += (i ? "L" : "M") + px(c.phase[i]).toFixed(1) + "," + py(c.mag[i]).toFixed(1);
        el("path", { d: d, fill: "none", stroke: col, "stroke-width": 1.5, "stroke-dasharray": c.solid ? "" : "5,4",
          "data-omega": BOUNDS[k].omega }, gBounds);
        if (!c.solid) continue;
        const lo = Math.min.apply(null, c.mag), hi = Math.max.apply(null, c.mag);
        if (hi - lo < 3) {  // a flat curve: labels of neighbouring frequencies would pile up at its top, so stagger them
          const i = Math.floor(c.phase.length * (0.1 + 0.8 * ((order++ * 0.37) % 1)));
          if (!best && c.mag[i] <= Y1 - 2) best = [c.phase[i], c.mag[i]];
          continue;
        }
        for (let i = 0; i < c.phase.length; i++) if (c.mag[i] <= Y1 - 2 && (!best || c.mag[i] > best[1])) best = [c.phase[i], c.mag[i]];
      }
      if (best) {
        const x = px(best[0]), anchor = x > SW - M.r - 40 ? "end" : "start";
        let y = py(best[1]) - 3;
        // move a label down past the labels already placed that it would overlap (about 36 x 11 px each)
        for (let tries = 0; tries < 6 && placed.some(function (b) { return Math.abs(b[0] - x) < 36 && Math.abs(b[1] - y) < 11; }); tries++) y += 11;
        placed.push([x, y]);
        text(gBounds, x + (anchor === "end" ? -2 : 2), y, fmt(BOUNDS[k].omega, 3), { fill: col, "font-weight": 600, "text-anchor": anchor });
      }
    }
  }
  function wrappedPath(re, im, n) {
    let d = "", prev = null;
    for (let k = 0; k < n; k++) {
      const p = wrap(phaseDeg(re[k], im[k])), m = 20 * Math.log10(Math.hypot(re[k], im[k]));
      if (!Number.isFinite(m)) { prev = null; continue; }
      const cm = Math.max(Y0 - 50, Math.min(Y1 + 50, m));
      d += (prev === null || Math.abs(p - prev) > 180 ? "M" : "L") + px(p).toFixed(2) + "," + py(cm).toFixed(2);
      prev = p;
    }
    return d;
  }
  function drawLoop() {
    gLoop.textContent = "";
    el("path", { d: wrappedPath(Lr, Li, nW), class: "loop", id: "loop-path" }, gLoop);
    for (let k = 0; k < nD; k++) {
      const p = wrap(phaseDeg(LDr[k], LDi[k])), m = 20 * Math.log10(Math.hypot(LDr[k], LDi[k]));
      const bad = violation[k] > 0;
      const c = el("circle", { cx: px(p), cy: py(Math.max(Y0 - 50, Math.min(Y1 + 50, m))), r: shown.has(k) ? 4 : 2.5,
        fill: bad ? "#d00" : (shown.has(k) ? colour(k) : "#777"), stroke: "#fff", "stroke-width": 0.8 }, gLoop);
      el("title", {}, c).textContent = fmt(WD[k], 4) + " rad/s" + (bad ? ": violates its bound by " + fmt(violation[k], 3) + " dB" : "");
    }
  }
  // the nominal loop at any frequency: exact G times P0 interpolated (log magnitude, unwrapped phase)
  function loopAt(w) {
    let k = 0;
    while (k < nW - 2 && W[k + 1] < w) k++;
    const t = Math.max(0, Math.min(1, Math.log(w / W[k]) / Math.log(W[k + 1] / W[k])));
    const a0 = Math.atan2(P0i[k], P0r[k]);
    let a1 = Math.atan2(P0i[k + 1], P0r[k + 1]);
    while (a1 - a0 > Math.PI) a1 -= 2 * Math.PI;
    while (a1 - a0 < -Math.PI) a1 += 2 * Math.PI;
    const lm = (1 - t) * Math.log(Math.hypot(P0r[k], P0i[k])) + t * Math.log(Math.hypot(P0r[k + 1], P0i[k + 1]));
    const ph = (1 - t) * a0 + t * a1;
    const g = G(Math.max(W[0], Math.min(W[nW - 1], w)));
    const l = cmul(g[0], g[1], Math.exp(lm) * Math.cos(ph), Math.exp(lm) * Math.sin(ph));
    return [wrap(phaseDeg(l[0], l[1])), 20 * Math.log10(Math.hypot(l[0], l[1]))];
  }
  let gainOmega = null;
  function chooseGainOmega() {  // the gain handle sits at the initial crossover (or mid-grid)
    for (let k = 1; k < nW; k++) if (Math.hypot(Lr[k - 1], Li[k - 1]) >= 1 && Math.hypot(Lr[k], Li[k]) < 1) { gainOmega = W[k]; return; }
    gainOmega = Math.sqrt(W[0] * W[nW - 1]);
  }
  function handleOmega(e) {
    const w = elementOmega(e);
    if (w !== null) return w;
    return e.type === "Gain" ? gainOmega : W[0];
  }
  function describe(e) {
    switch (e.type) {
      case "Gain": return "gain " + fmt(e.k, 5) + (D.controllerUnit ? " " + D.controllerUnit : "") + " (" + fmt(20 * Math.log10(Math.abs(e.k)), 4) + " dB)";
      case "Integrator": return "integrator 1/s" + (e.count > 1 ? "^" + e.count : "");
      case "Differentiator": return "differentiator s" + (e.count > 1 ? "^" + e.count : "");
      case "RealZero": return "real zero at " + fmt(-e.omega, 5) + " rad/s";
      case "RealPole": return "real pole at " + fmt(-e.omega, 5) + " rad/s";
      default: return (e.type === "ComplexZero" ? "complex zero" : "complex pole") + " pair, omega_n " + fmt(e.omega_n, 5) + " rad/s, zeta " + fmt(e.zeta, 4);
    }
  }
  function buildHandles() {
    gHandles.textContent = "";
    elements.forEach(function (e, i) {
      const g = el("g", { class: "handle", tabindex: 0, role: "button", id: "handle-" + i, "data-index": i, "data-type": e.type }, gHandles);
      el("circle", { r: 9, class: "ring" }, g);
      const s = { stroke: "#000", "stroke-width": 2, fill: "none" };
      if (e.type === "Gain") el("path", Object.assign({ d: "M0,-6L6,0L0,6L-6,0Z", fill: "#000" }, {}), g);
      else if (e.type === "RealPole" || e.type === "ComplexPole" || e.type === "Integrator") el("path", Object.assign({ d: "M-5,-5L5,5M-5,5L5,-5" }, s), g);
      else el("circle", Object.assign({ r: 5 }, s), g);
      if (e.type.startsWith("Complex")) el("circle", { r: 12, fill: "none", stroke: "#000", "stroke-width": 1, "stroke-dasharray": "2,2" }, g);
      if (e.type === "Integrator" || e.type === "Differentiator") text(g, 8, -8, e.type === "Integrator" ? "1/s" : "s");
      el("title", {}, g);
      g.addEventListener("pointerdown", startDrag);
      g.addEventListener("keydown", onKey);
      g.addEventListener("focus", function () { select(i, false); });
    });
    // the gain handle is drawn last, on top of any handle at the same place (and so comes last in the Tab order)
    const gain = gHandles.querySelector('[data-type="Gain"]');
    if (gain) gHandles.appendChild(gain);
  }
  function placeHandles() {
    elements.forEach(function (e, i) {
      const g = document.getElementById("handle-" + i);
      let p = loopAt(handleOmega(e));
      // on a pole of G (e.g. an undamped pair at its own frequency) the loop is infinite: place the handle beside it
      if (!(Number.isFinite(p[0]) && Number.isFinite(p[1]))) p = loopAt(handleOmega(e) * 1.001);
      if (!Number.isFinite(p[0])) p[0] = -180;
      if (Number.isNaN(p[1])) p[1] = Y1;
      const y = Math.max(M.t, Math.min(SH - M.b, py(p[1])));
      g.setAttribute("transform", "translate(" + px(p[0]).toFixed(2) + "," + y.toFixed(2) + ")");
      g.classList.toggle("selected", i === selected);
      const w = handleOmega(e), off = w < W[0] || w > W[nW - 1];
      g.classList.toggle("offgrid", off);
      const what = describe(e) + (off ? " (beyond the frequency grid " + fmt(W[0], 3) + ".." + fmt(W[nW - 1], 3) + " rad/s: drawn at its end)" : "");
      g.setAttribute("aria-label", what);
      g.querySelector("title").textContent = what;
    });
  }

  // ---- editing -----------------------------------------------------------------------------------------------
  function clampZeta(z) { const s = z < 0 ? -1 : 1; return s * Math.min(0.999, Math.max(1e-4, Math.abs(z))); }
  function moved(e0, dx, dy) {  // the element after a drag of (dx, dy) px from e0 (see the drag rules)
    const e = clone(e0);
    if (e.type === "Gain") { e.k = e0.k * Math.pow(10, (-dy / pxPerDb()) / 20); return e; }
    const f = Math.pow(10, dx / PXD);
    if (e.type === "RealZero" || e.type === "RealPole") e.omega = e0.omega * f;
    if (e.type === "ComplexZero" || e.type === "ComplexPole") {
      e.omega_n = e0.omega_n * f;
      if (dy !== 0) e.zeta = clampZeta((e0.zeta === 0 ? 1e-3 : e0.zeta) * Math.pow(10, -dy / PXD));
    }
    return e;
  }
  let drag = null;
  function startDrag(ev) {
    const i = +ev.currentTarget.getAttribute("data-index");
    ev.preventDefault();
    ev.currentTarget.focus();
    select(i, false);
    drag = { i: i, x0: ev.clientX, y0: ev.clientY, e0: clone(elements[i]), pointer: ev.pointerId };
    try { svg.setPointerCapture(ev.pointerId); } catch (err) { /* synthetic pointer */ }
  }
  function onMove(ev) {
    if (!drag) return;
    elements[drag.i] = moved(drag.e0, ev.clientX - drag.x0, ev.clientY - drag.y0);
    update();
  }
  function endDrag(ev) {
    if (!drag) return;
    onMove(ev);
    drag = null;
    refreshTable();
  }
  // pointer events reach the window (they bubble from the captured SVG): one listener each
  window.addEventListener("pointermove", onMove);
  window.addEventListener("pointerup", endDrag);
  window.addEventListener("pointercancel", function () {  // the system took the pointer: undo this drag
    if (!drag) return;
    elements[drag.i] = drag.e0;
    drag = null;
    update(); refreshTable();
  });
  function changeGain(db) {
    const i = elements.findIndex(function (e) { return e.type === "Gain"; });
    if (i < 0) { elements.unshift({ type: "Gain", k: Math.pow(10, db / 20) }); rebuild(); return; }
    elements[i] = Object.assign(clone(elements[i]), { k: elements[i].k * Math.pow(10, db / 20) });
    update(); refreshTable();
  }
  function remove(i) {
    if (elements[i].type === "Gain") { say("the gain stays: change it with + and - or its field"); return; }
    elements.splice(i, 1);
    selected = Math.min(selected, elements.length - 1);
    rebuild();
    const h = document.getElementById("handle-" + selected);
    if (h) h.focus();
  }
  function onKey(ev) {
    const i = +ev.currentTarget.getAttribute("data-index");
    const step = ev.shiftKey ? 0.5 : 5;
    const e = elements[i];
    let dx = 0, dy = 0;
    switch (ev.key) {
      case "ArrowLeft": dx = -step; break;
      case "ArrowRight": dx = step; break;
      case "ArrowUp": dy = -step; break;
      case "ArrowDown": dy = step; break;
      case "+": case "=": changeGain(1); ev.preventDefault(); ev.stopPropagation(); return;
      case "-": case "_": changeGain(-1); ev.preventDefault(); ev.stopPropagation(); return;
      case "Delete": case "Backspace": remove(i); ev.preventDefault(); return;
      default: return;
    }
    ev.preventDefault();
    if (e.type === "Gain" && dy === 0) return;
    elements[i] = moved(e, dx, dy);
    update(); refreshTable();
  }
  function select(i, focus) {
    selected = i;
    document.querySelectorAll("#elements tbody tr").forEach(function (tr, j) { tr.classList.toggle("sel", j === i); });
    document.querySelectorAll(".handle").forEach(function (g, j) { g.classList.toggle("selected", j === i); });
    if (focus) { const h = document.getElementById("handle-" + i); if (h) h.focus(); }
  }
  function newElement(type) {
    const w = Number(gainOmega.toPrecision(3));
    switch (type) {
      case "RealZero": case "RealPole": return { type: type, omega: w };
      case "ComplexZero": case "ComplexPole": return { type: type, omega_n: w, zeta: 0.5 };
      default: return { type: type, count: 1 };
    }
  }
  function valid(e, field, v) {
    if (!Number.isFinite(v)) return "a finite number";
    if (field === "count") return Number.isInteger(v) && v >= 1 ? null : "a whole number >= 1";
    if (field === "zeta") return v > -1 && v < 1 ? null : "a damping ratio in (-1, 1)";
    if (field === "omega_n") return v > 0 ? null : "a frequency > 0";
    return v !== 0 ? null : "a nonzero number";
  }

  // ---- tables ------------------------------------------------------------------------------------------------------
  const elementBody = document.querySelector("#elements tbody");
  function refreshTable() {
    elementBody.textContent = "";
    elements.forEach(function (e, i) {
      const tr = document.createElement("tr");
      if (i === selected) tr.classList.add("sel");
      const name = document.createElement("td");
      name.textContent = e.type;
      name.addEventListener("click", function () { select(i, true); });
      tr.appendChild(name);
      const td = document.createElement("td");
      for (const f of FIELDS[e.type]) {
        const label = document.createElement("label");
        label.textContent = f + " ";
        const input = document.createElement("input");
        input.type = "number"; input.className = "param"; input.step = "any"; input.value = String(e[f]);
        input.id = "param-" + i + "-" + f;
        input.addEventListener("change", function () {
          const v = input.value.trim() === "" ? NaN : Number(input.value), why = valid(e, f, v);
          if (why) { say(e.type + "." + f + " must be " + why + ", got " + input.value); input.value = String(elements[i][f]); return; }
          elements[i] = Object.assign(clone(elements[i]), { [f]: v });
          update(); say("");
        });
        label.appendChild(input);
        td.appendChild(label);
        td.appendChild(document.createTextNode(" "));
      }
      tr.appendChild(td);
      const del = document.createElement("td");
      if (e.type !== "Gain") {
        const b = document.createElement("button");
        b.type = "button"; b.textContent = "delete"; b.setAttribute("aria-label", "delete " + describe(e));
        b.addEventListener("click", function () { remove(i); });
        del.appendChild(b);
      }
      tr.appendChild(del);
      elementBody.appendChild(tr);
    });
  }
  const violationBody = document.querySelector("#violations tbody");
  const violationRows = [];
  function buildViolationTable() {
    for (let k = 0; k < nD; k++) {
      const tr = document.createElement("tr");
      const c = document.createElement("td");
      const box = document.createElement("input");
      box.type = "checkbox"; box.checked = shown.has(k); box.setAttribute("aria-label", "show the bound at " + fmt(WD[k], 4) + " rad/s");
      box.addEventListener("change", function () { if (box.checked) shown.add(k); else shown.delete(k); drawBounds(); drawLoop(); });
      c.appendChild(box);
      tr.appendChild(c);
      const cells = [];
      for (let j = 0; j < 4; j++) { const td = document.createElement("td"); td.className = "num"; tr.appendChild(td); cells.push(td); }
      cells[0].textContent = fmt(WD[k], 4);
      cells[0].style.color = colour(k);
      violationBody.appendChild(tr);
      violationRows.push({ tr: tr, cells: cells, box: box });
    }
  }
  function refreshViolations() {
    let count = 0, worst = 0, at = 0;
    for (let k = 0; k < nD; k++) {
      const r = violationRows[k];
      r.cells[1].textContent = fmt(20 * Math.log10(Math.hypot(LDr[k], LDi[k])), 4);
      r.cells[2].textContent = fmt(wrap(phaseDeg(LDr[k], LDi[k])), 4);
      r.cells[3].textContent = violation[k] > 0 ? fmt(violation[k], 3) : "0";
      r.tr.classList.toggle("bad", violation[k] > 0);
      if (violation[k] > 0) { count++; if (violation[k] > worst) { worst = violation[k]; at = k; } }
    }
    const st = document.getElementById("status");
    st.textContent = count ? count + " of " + nD + " design frequencies violate their bounds; worst " + fmt(worst, 3) + " dB at " + fmt(WD[at], 4) + " rad/s"
      : "every design frequency meets its bound (" + nD + " frequencies)";
    st.className = count ? "bad" : "good";
  }
  function say(s) { if (s) { const st = document.getElementById("status"); st.textContent = s; st.className = "bad"; } }

  // ---- closed-loop envelope panels -------------------------------------------------------------------------------
  const envBox = document.getElementById("envelopes");
  const EW = 440, EH = 260, EM = { l: 58, r: 12, t: 24, b: 40 };
  const lw0 = Math.log10(W[0]), lw1 = Math.log10(W[nW - 1]);
  const ex = function (w) { return EM.l + (Math.log10(w) - lw0) / (lw1 - lw0) * (EW - EM.l - EM.r); };
  const panels = FUNCS.map(function (f, n) {
    const s = el("svg", { width: EW, height: EH, id: "envelope-" + f.key + (f.key === "general" ? "-" + n : ""), role: "img",
      "aria-label": "min and max of " + f.formula + " over the family" });
    envBox.appendChild(s);
    return { svg: s, g: el("g", {}, s), f: f };
  });
  function drawEnvelopes() {
    panels.forEach(function (pn, n) {
      const env = envelopes[n], f = pn.f, g = pn.g;
      g.textContent = "";
      const mx = Array.from(env.max, function (a) { return 20 * Math.log10(a); });
      const mn = Array.from(env.min, function (a) { return 20 * Math.log10(a); });
      let lo = Infinity, hi = -Infinity;
      for (const a of mx.concat(mn)) if (Number.isFinite(a)) { lo = Math.min(lo, a); hi = Math.max(hi, a); }
      for (const l of f.limits) for (const a of l.db) if (Number.isFinite(a)) { lo = Math.min(lo, a); hi = Math.max(hi, a); }
      lo = Math.max(lo, hi - 160);
      const ylo = Math.floor(lo / 20) * 20, yhi = Math.max(ylo + 20, Math.ceil(hi / 20) * 20);
      const ey = function (d) { return EM.t + (yhi - Math.max(ylo - 5, Math.min(yhi + 5, d))) / (yhi - ylo) * (EH - EM.t - EM.b); };
      for (let d = ylo; d <= yhi; d += 20) {
        el("line", { x1: EM.l, x2: EW - EM.r, y1: ey(d), y2: ey(d), class: "grid" }, g);
        text(g, EM.l - 5, ey(d) + 4, String(d), { "text-anchor": "end" });
      }
      for (let p = Math.ceil(lw0); p <= Math.floor(lw1); p++) {
        el("line", { x1: ex(Math.pow(10, p)), x2: ex(Math.pow(10, p)), y1: EM.t, y2: EH - EM.b, class: "grid" }, g);
        const t = text(g, ex(Math.pow(10, p)), EH - EM.b + 14, "10", { "text-anchor": "middle" });
        const sup = document.createElementNS(SVGNS, "tspan"); sup.setAttribute("dy", "-5"); sup.setAttribute("font-size", "8"); sup.textContent = String(p);
        t.appendChild(sup);
      }
      el("rect", { x: EM.l, y: EM.t, width: EW - EM.l - EM.r, height: EH - EM.t - EM.b, class: "axis" }, g);
      text(g, (EM.l + EW - EM.r) / 2, EH - 6, "frequency \u03c9 (rad/s)", { "text-anchor": "middle" });
      const ylab = f.formula + (f.unit ? " (dB re 1 " + f.unit + ")" : " (dB)");
      text(g, 13, (EM.t + EH - EM.b) / 2, ylab, { "text-anchor": "middle", transform: "rotate(-90 13 " + (EM.t + EH - EM.b) / 2 + ")" });
      text(g, EM.l, 15, "family min/max of " + f.formula + (f.labels.length ? " (" + f.labels.join(", ") + ")" : ""), { "font-weight": 600 });
      let band = "", top = "", bot = "";
      for (let k = 0; k < nW; k++) if (Number.isFinite(mx[k])) top += (top ? "L" : "M") + ex(W[k]).toFixed(1) + "," + ey(mx[k]).toFixed(1);
      for (let k = 0; k < nW; k++) if (Number.isFinite(mn[k])) bot += (bot ? "L" : "M") + ex(W[k]).toFixed(1) + "," + ey(mn[k]).toFixed(1);
      for (let k = nW - 1; k >= 0; k--) if (Number.isFinite(mn[k])) band += "L" + ex(W[k]).toFixed(1) + "," + ey(mn[k]).toFixed(1);
      el("path", { d: top + band + "Z", fill: "rgba(30, 90, 200, 0.15)", stroke: "none" }, g);
      el("path", { d: top, fill: "none", stroke: "#1e5ac8", "stroke-width": 1.5, class: "env-max" }, g);
      el("path", { d: bot, fill: "none", stroke: "#1e5ac8", "stroke-width": 1, "stroke-dasharray": "4,3", class: "env-min" }, g);
      f.limits.forEach(function (l, j) {
        let d = "", on = false;
        for (let k = 0; k < nW; k++) {
          if (!Number.isFinite(l.db[k])) { on = false; continue; }
          d += (on ? "L" : "M") + ex(W[k]).toFixed(1) + "," + ey(l.db[k]).toFixed(1); on = true;
        }
        el("path", { d: d, fill: "none", stroke: "#c0392b", "stroke-width": 1.5, "stroke-dasharray": j % 2 ? "6,3" : "" }, g);
      });
      const leg = el("g", {}, g);
      const items = [["max over members", "#1e5ac8", ""], ["min over members", "#1e5ac8", "4,3"]]
        .concat(f.limits.map(function (l, j) { return [l.label, "#c0392b", j % 2 ? "6,3" : ""]; }));
      const lw = 34 + 6.3 * Math.max.apply(null, items.map(function (it) { return it[0].length; }));
      const lx = EW - EM.r - lw - 2;
      el("rect", { x: lx, y: EM.t + 2, width: lw, height: 13 * items.length + 4, fill: "rgba(255,255,255,0.85)", stroke: "#ddd" }, leg);
      items.forEach(function (it, j) {
        const y = EM.t + 14 + 13 * j;
        el("line", { x1: lx + 4, x2: lx + 24, y1: y - 4, y2: y - 4, stroke: it[1], "stroke-width": 1.5, "stroke-dasharray": it[2] }, leg);
        text(leg, lx + 28, y, it[0]);
      });
    });
  }

  // ---- main loop -----------------------------------------------------------------------------------------------------
  function update() {
    computeLoop();
    computeEnvelopes();
    drawLoop();
    placeHandles();
    refreshViolations();
    drawEnvelopes();
    const sel = elements[selected];
    if (sel && !document.activeElement.classList.contains("param")) {
      for (const f of FIELDS[sel.type]) { const inp = document.getElementById("param-" + selected + "-" + f); if (inp) inp.value = String(sel[f]); }
    }
  }
  function rebuild() { buildHandles(); refreshTable(); update(); }
  function setRange(lo, hi) {
    if (!(Number.isFinite(lo) && Number.isFinite(hi) && hi > lo)) { say("the magnitude axis needs from < to"); return; }
    Y0 = lo; Y1 = hi;
    document.getElementById("ymin").value = Y0; document.getElementById("ymax").value = Y1;
    drawStatic(); drawBounds(); update();
  }
  function exportController() {
    const text = JSON.stringify(controllerDocument());
    document.getElementById("export-json").value = text;
    document.getElementById("export-python").value = pythonExpression();
    document.getElementById("download").href = "data:application/json;charset=utf-8," + encodeURIComponent(text);
    return text;
  }
  document.querySelectorAll("button[data-add]").forEach(function (b) {
    b.addEventListener("click", function () {
      elements.push(newElement(b.getAttribute("data-add")));
      selected = elements.length - 1;
      rebuild();
      document.getElementById("handle-" + selected).focus();
    });
  });
  // the mouse wheel over the chart zooms the magnitude axis about the pointer (10 % a notch)
  svg.addEventListener("wheel", function (ev) {
    ev.preventDefault();
    const r = svg.getBoundingClientRect(), at = Y1 - (ev.clientY - r.top - M.t) / pxPerDb();
    const f = ev.deltaY > 0 ? 1.1 : 1 / 1.1;
    setRange(Math.round(at - (at - Y0) * f), Math.round(at + (Y1 - at) * f));
  }, { passive: false });
  // + and - change the gain wherever the focus is, except in a text field
  document.addEventListener("keydown", function (ev) {
    const tag = ev.target && ev.target.tagName;
    if (tag === "INPUT" || tag === "TEXTAREA" || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    if (ev.key === "+" || ev.key === "=") { changeGain(1); ev.preventDefault(); }
    if (ev.key === "-" || ev.key === "_") { changeGain(-1); ev.preventDefault(); }
  });
  document.getElementById("reset").addEventListener("click", function () { elements = clone(initialElements); selected = 0; rebuild(); });
  document.getElementById("export").addEventListener("click", exportController);
  document.getElementById("ymin").addEventListener("change", function () { setRange(Number(this.value), Y1); });
  document.getElementById("ymax").addEventListener("change", function () { setRange(Y0, Number(this.value)); });
  document.getElementById("show-violated").addEventListener("click", function () {
    shown.clear();
    for (let k = 0; k < nD; k++) if (violation[k] > 0) shown.add(k);
    violationRows.forEach(function (r, k) { r.box.checked = shown.has(k); });
    drawBounds(); drawLoop();
  });
  document.getElementById("nichols-legend").innerHTML =
    "<span>\u2014 nominal loop L0 = G P0 (dots: design frequencies, red: violated)</span>" +
    "<span>bound curves: solid upper part, dashed lower part, labelled with \u03c9 in rad/s</span>" +
    "<span style='color:#d00'>+ critical point (\u2212180 deg, 0 dB)</span>";

  computeLoop();
  chooseGainOmega();
  initialRange();
  document.getElementById("ymin").value = Y0; document.getElementById("ymax").value = Y1;
  buildViolationTable();
  drawStatic();
  drawBounds();
  rebuild();
  exportController();

  // ---- a hook for tests and scripts ----------------------------------------------------------------------------------
  window.trilayerShaping = {
    pxPerDecade: PXD,
    pxPerDb: pxPerDb,
    elements: function () { return clone(elements); },
    controllerJSON: function () { return JSON.stringify(controllerDocument()); },
    exportController: exportController,
    pythonExpression: pythonExpression,
    loopAtDesign: function () { return { omega: Array.from(WD), re: Array.from(LDr), im: Array.from(LDi) }; },
    loopOnGrid: function () { return { re: Array.from(Lr), im: Array.from(Li) }; },
    violations: function () { return Array.from(violation, function (v) { return Number.isFinite(v) ? v : null; }); },
    envelopes: function () { return envelopes.map(function (e) { return { key: e.key, min: Array.from(e.min), max: Array.from(e.max) }; }); },
    handleCentre: function (i) { const r = document.getElementById("handle-" + i).getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; },
    ready: true
  };
})();
