"use strict";
// Time-series plots on a 2D canvas: a few named series, each of (t, value) points,
// drawn over a window of the last `span` seconds with auto-scaled y. No library.
(function (global) {
  const COLOURS = ["#4fb3ff", "#3ecf6e", "#f2c94c", "#ff8a3d", "#c78bff", "#ff6fa8"];

  class Series {
    constructor(name, colour, dashed) {
      this.name = name; this.colour = colour; this.dashed = !!dashed;
      this.t = []; this.v = [];
    }
    push(t, v, keep) {
      this.t.push(t); this.v.push(v);
      // Bounded: drop the oldest points past the window (in chunks, cheaply).
      if (this.t.length > 64 && this.t[0] < t - keep) {
        let cut = 0;
        while (cut < this.t.length && this.t[cut] < t - keep) cut++;
        this.t.splice(0, cut); this.v.splice(0, cut);
      }
    }
    clear() { this.t = []; this.v = []; }
    // A break in the line before point `index` (a NaN value: the curve stops there and
    // starts again after it), e.g. where the axes' frame changed.
    breakAt(index) {
      if (index <= 0 || index > this.t.length || Number.isNaN(this.v[index - 1])) return;
      const t = index < this.t.length ? this.t[index] : this.t[index - 1];
      this.t.splice(index, 0, t); this.v.splice(index, 0, NaN);
    }
  }

  class Plot {
    // options: {title, unit, names: [..], span: s, keep: s, dashed: [..], colours: [..], x: "time"|"seconds"}
    constructor(canvas, options) {
      this.canvas = canvas;
      this.title = options.title || "";
      this.unit = options.unit || "";
      this.span = options.span || 300;
      this.keep = options.keep || 900;
      this.xMode = options.x || "time";
      this.series = (options.names || []).map((n, i) =>
        new Series(n, (options.colours || COLOURS)[i % COLOURS.length], (options.dashed || [])[i]));
      this.dirty = true;
    }
    add(name, colour, dashed) {
      const s = new Series(name, colour || COLOURS[this.series.length % COLOURS.length], dashed);
      this.series.push(s); this.dirty = true; return s;
    }
    push(index, t, v) {
      if (v === null || v === undefined || !isFinite(v)) return;
      this.series[index].push(t, v, this.keep); this.dirty = true;
    }
    clear() { this.series.forEach((s) => s.clear()); this.dirty = true; }

    draw(now) {
      const c = this.canvas;
      const dpr = global.devicePixelRatio || 1;
      const w = Math.max(50, c.clientWidth), h = Math.max(40, c.clientHeight);
      if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
        c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
      }
      const g = c.getContext("2d");
      g.setTransform(dpr, 0, 0, dpr, 0, 0);
      g.clearRect(0, 0, w, h);
      const left = 58, right = 8, top = 16, bottom = 16;
      const pw = w - left - right, ph = h - top - bottom;

      let t1, t0;
      if (this.xMode === "time") { t1 = now; t0 = now - this.span; }
      else {
        t0 = Infinity; t1 = -Infinity;
        for (const s of this.series) if (s.t.length) { t0 = Math.min(t0, s.t[0]); t1 = Math.max(t1, s.t[s.t.length - 1]); }
        if (!isFinite(t0)) { t0 = 0; t1 = 1; }
        if (t1 - t0 < 1e-6) t1 = t0 + 1;
      }
      let lo = Infinity, hi = -Infinity;
      for (const s of this.series)
        for (let i = 0; i < s.t.length; i++) if (s.t[i] >= t0 && !Number.isNaN(s.v[i])) { lo = Math.min(lo, s.v[i]); hi = Math.max(hi, s.v[i]); }
      if (!isFinite(lo)) { lo = -1; hi = 1; }
      if (hi - lo < 1e-9) { const m = Math.max(Math.abs(hi) * 1e-3, 1e-6); lo -= m; hi += m; }
      const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
      const X = (t) => left + (t - t0) / (t1 - t0) * pw;
      const Y = (v) => top + (1 - (v - lo) / (hi - lo)) * ph;

      // Grid and labels.
      g.font = "10px 'DejaVu Sans Mono', monospace";
      g.strokeStyle = "#1e2833"; g.fillStyle = "#6d8093"; g.lineWidth = 1;
      const ticks = niceTicks(lo, hi, Math.max(2, Math.floor(ph / 28)));
      for (const v of ticks) {
        const y = Math.round(Y(v)) + 0.5;
        g.beginPath(); g.moveTo(left, y); g.lineTo(left + pw, y); g.stroke();
        g.fillText(formatTick(v, ticks), 4, y + 3);
      }
      g.fillStyle = "#8496a8";
      g.fillText(this.title + (this.unit ? " (" + this.unit + ")" : ""), left, 11);
      if (this.xMode === "time") {
        g.fillStyle = "#566778";
        g.fillText("-" + formatSpan(this.span), left, h - 3);
        g.fillText("now", left + pw - 20, h - 3);
      } else {
        g.fillStyle = "#566778";
        g.fillText("0 s", left, h - 3);
        g.fillText((t1 - t0).toFixed(2) + " s", left + pw - 44, h - 3);
      }
      // Legend.
      let lx = left + pw;
      g.textAlign = "right";
      for (let i = this.series.length - 1; i >= 0; i--) {
        const s = this.series[i];
        if (!s.name) continue;
        g.fillStyle = s.colour; g.fillText(s.name, lx, 11);
        lx -= g.measureText(s.name).width + 10;
      }
      g.textAlign = "left";
      // Curves, thinned to about one point per pixel column.
      g.save();
      g.beginPath(); g.rect(left, top - 2, pw, ph + 4); g.clip();
      for (const s of this.series) {
        if (!s.t.length) continue;
        g.strokeStyle = s.colour; g.lineWidth = s.dashed ? 1.2 : 1.6;
        g.setLineDash(s.dashed ? [5, 4] : []);
        g.beginPath();
        let started = false, lastX = -1;
        for (let i = 0; i < s.t.length; i++) {
          if (s.t[i] < t0 - 1) continue;
          if (Number.isNaN(s.v[i])) { started = false; continue; }  // a break (Series.breakAt)
          const x = X(s.t[i]);
          if (started && x - lastX < 0.5 && i < s.t.length - 1) continue;
          const y = Y(s.v[i]);
          if (!started) { g.moveTo(x, y); started = true; } else g.lineTo(x, y);
          lastX = x;
        }
        if (this.xMode === "time" && started && !Number.isNaN(s.v[s.v.length - 1])) g.lineTo(X(now), Y(s.v[s.v.length - 1]));
        g.stroke();
      }
      g.restore();
      g.setLineDash([]);
      this.dirty = false;
    }
  }

  function niceTicks(lo, hi, count) {
    const raw = (hi - lo) / count;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }
  function formatTick(v, ticks) {
    const step = ticks.length > 1 ? Math.abs(ticks[1] - ticks[0]) : 1;
    const digits = Math.max(0, Math.min(7, -Math.floor(Math.log10(step))));
    return v.toFixed(digits);
  }
  function formatSpan(s) { return s >= 60 ? (s / 60) + " min" : s + " s"; }

  global.HexPlot = { Plot };
})(window);
