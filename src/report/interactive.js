// The interactive page of `rotordaq analyze --html OUT --interactive`
// (src/report/interactive.rs inlines this after uPlot and the data).
//
// Per channel: the waveform and the amplitude spectrum as uPlot charts.
// Drag: zoom (x); shift+drag: pan; double-click or "reset": full range.
// Cursors on the spectra: harmonic (f, 2f, 3f, ... up to the top of the
// frequency range shown, at most 50) and sideband (f_c +- k df, k <= K).
// A click on a spectrum places the cursor, snapped to the largest point
// within 4 px of it (typed values are not snapped); so does the URL hash, parts
// joined by "&": `harmonic=F`, `sideband=FC,DF[,K]`, and `x=LO,HI` zooms
// the spectra (for links and the browser test). Readouts: per marker the largest point of
// the spectrum within one frequency bin (the report's own reading of a
// line, without its window-model refinement), its frequency and amplitude,
// and the marker's frequency as orders of each shaft of the report.
(function () {
  "use strict";
  var status = document.getElementById("status");
  function fail(msg) {
    status.setAttribute("data-error", String(msg));
    status.textContent = "interactive plots failed: " + msg;
  }
  window.addEventListener("error", function (e) {
    fail(e.message);
  });
  var D = JSON.parse(document.getElementById("report-data").textContent);
  var MAX_HARMONICS = 50;
  var state = { mode: "none", hf: NaN, fc: NaN, df: NaN, k: 3 };
  var specPlots = []; // {u, ch, i}
  var allPlots = []; // {u, x0, x1}
  var logY = false;

  function fmtF(v) {
    return v.toFixed(3);
  }
  function fmtA(v) {
    return v == null || !isFinite(v) ? "-" : v.toExponential(3);
  }
  function fmtTick(v) {
    if (v == null) return "";
    var a = Math.abs(v);
    if (a === 0) return "0";
    if (a < 1e-3 || a >= 1e5) return v.toExponential(1);
    return String(+v.toPrecision(4));
  }

  // Orders of the shafts: "2.000 X1 (inner), 1.556 X2 (outer)".
  function orders(f) {
    return D.shafts
      .filter(function (s) {
        return s.hz > 0;
      })
      .map(function (s) {
        return (f / s.hz).toFixed(3) + " " + s.label + " (" + s.name + ")";
      })
      .join(", ");
  }

  // The largest point within tol Hz of f (one bin when not given):
  // [frequency, amplitude] or null.
  function lineAt(ch, f, tol) {
    var xs = ch.spec.x,
      ys = ch.spec.y;
    if (!(tol > 0)) tol = Math.max(ch.spec.df, 1e-12) * 1.0000001;
    var lo = 0,
      hi = xs.length;
    while (lo < hi) {
      var mid = (lo + hi) >> 1;
      if (xs[mid] < f - tol) lo = mid + 1;
      else hi = mid;
    }
    var best = null;
    for (var j = lo; j < xs.length && xs[j] <= f + tol; j++) {
      if (ys[j] != null && (best === null || ys[j] > best[1])) best = [xs[j], ys[j]];
    }
    return best;
  }

  // The markers of the current cursor: [{f, tag}] within [0, fmax].
  function markers(fmax) {
    var m = [];
    if (state.mode === "harmonic" && state.hf > 0) {
      for (var k = 1; k <= MAX_HARMONICS && k * state.hf <= fmax; k++) {
        m.push({ f: k * state.hf, tag: String(k), k: k });
      }
    } else if (state.mode === "sideband" && state.fc > 0 && state.df > 0) {
      for (var j = -state.k; j <= state.k; j++) {
        var f = state.fc + j * state.df;
        if (f > 0 && f <= fmax) {
          m.push({ f: f, tag: j === 0 ? "fc" : (j > 0 ? "+" : "") + j, k: j });
        }
      }
    }
    return m;
  }

  function drawMarkers(u) {
    var ch = u._ch;
    if (!ch) return;
    var ms = markers(ch.spec.fmax);
    if (!ms.length) return;
    var ctx = u.ctx,
      b = u.bbox,
      x0 = u.scales.x.min,
      x1 = u.scales.x.max;
    var px = window.devicePixelRatio || 1;
    ctx.save();
    ctx.lineWidth = 1 * px;
    ctx.setLineDash([4 * px, 3 * px]);
    ctx.font = Math.round(10 * px) + "px sans-serif";
    ctx.textAlign = "center";
    ms.forEach(function (m) {
      if (m.f < x0 || m.f > x1) return;
      var x = Math.round(u.valToPos(m.f, "x", true)) + 0.5;
      var c = state.mode === "harmonic" ? "#b42318" : m.k === 0 ? "#2b8a3e" : "#d9480f";
      ctx.strokeStyle = c;
      ctx.fillStyle = c;
      ctx.beginPath();
      ctx.moveTo(x, b.top);
      ctx.lineTo(x, b.top + b.height);
      ctx.stroke();
      ctx.fillText(m.tag, x, b.top + 10 * px);
    });
    ctx.restore();
  }

  // The readout table of channel i's cursor markers up to the top of the
  // frequency range plot u shows.
  function readout(i, u) {
    var ch = D.channels[i];
    var el = document.getElementById("ro-" + i);
    var top = Math.min(ch.spec.fmax, u.scales.x.max);
    var ms = markers(isFinite(top) ? top : ch.spec.fmax);
    if (!ms.length) {
      el.innerHTML = "";
      return;
    }
    var head =
      state.mode === "harmonic"
        ? "harmonic cursor f = " + fmtF(state.hf) + " Hz (" + orders(state.hf) + ")"
        : "sideband cursor f_c = " + fmtF(state.fc) + " Hz, spacing " + fmtF(state.df) + " Hz (" +
          orders(state.df) + ")";
    var t = document.createElement("table");
    t.className = "ro";
    t.setAttribute("data-mode", state.mode);
    var cap = document.createElement("caption");
    cap.textContent = head;
    t.appendChild(cap);
    var hr = t.insertRow();
    [
      state.mode === "harmonic" ? "k" : "k (f_c + k df)",
      "marker (Hz)",
      "line at (Hz)",
      "amplitude (" + ch.unit + ")",
      "marker in shaft orders",
    ].forEach(function (h) {
      var th = document.createElement("th");
      th.textContent = h;
      hr.appendChild(th);
    });
    ms.forEach(function (m) {
      var r = t.insertRow();
      var l = lineAt(ch, m.f);
      r.setAttribute("data-k", String(m.k));
      r.setAttribute("data-f", fmtF(m.f));
      if (l) {
        r.setAttribute("data-line-f", String(l[0]));
        r.setAttribute("data-a", String(l[1]));
      }
      [m.tag, fmtF(m.f), l ? fmtF(l[0]) : "-", l ? fmtA(l[1]) : "-", orders(m.f)].forEach(function (v, j) {
        var c = r.insertCell();
        c.textContent = v;
        if (j > 0 && j < 4) c.className = "n";
      });
    });
    el.innerHTML = "";
    el.appendChild(t);
  }

  function refresh() {
    document.getElementById("hf").value = state.hf > 0 ? fmtF(state.hf) : "";
    document.getElementById("fc").value = state.fc > 0 ? fmtF(state.fc) : "";
    document.getElementById("sd").value = state.df > 0 ? fmtF(state.df) : "";
    document.getElementById("sk").value = String(state.k);
    var radios = document.querySelectorAll("input[name=mode]");
    for (var j = 0; j < radios.length; j++) radios[j].checked = radios[j].value === state.mode;
    specPlots.forEach(function (p) {
      p.u.redraw(false);
      readout(p.i, p.u);
    });
  }

  // Pan with shift+drag: the x range follows the mouse.
  function startPan(u, e) {
    var x0 = u.scales.x.min,
      x1 = u.scales.x.max,
      cx = e.clientX,
      w = u.over.getBoundingClientRect().width || 1,
      lim = u._lim;
    function move(ev) {
      var d = ((ev.clientX - cx) / w) * (x1 - x0);
      var a = x0 - d,
        b = x1 - d;
      if (a < lim[0]) {
        b += lim[0] - a;
        a = lim[0];
      }
      if (b > lim[1]) {
        a -= b - lim[1];
        b = lim[1];
      }
      u.setScale("x", { min: Math.max(a, lim[0]), max: Math.min(b, lim[1]) });
    }
    function up() {
      document.removeEventListener("mousemove", move);
      document.removeEventListener("mouseup", up);
    }
    document.addEventListener("mousemove", move);
    document.addEventListener("mouseup", up);
    e.preventDefault();
  }

  // A uPlot chart of channel ch's waveform or spectrum in el (null, with a
  // note, for a series too short to plot).
  function plot(el, ch, i, kind) {
    var s = kind === "spec" ? ch.spec : ch.wave;
    if (s.x.length < 2) {
      el.textContent = ch.name + ": too few points to plot";
      return null;
    }
    var ys = s.y;
    if (kind === "spec" && logY) {
      ys = ys.map(function (v) {
        return v != null && v > 0 ? v : null;
      });
    }
    var lim = [s.x[0], s.x[s.x.length - 1]];
    var opts = {
      title: kind === "spec" ? ch.name + " amplitude spectrum" : ch.name + " waveform",
      width: Math.max(320, el.clientWidth || 900),
      height: 280,
      scales: {
        x: { time: false, range: function (u, a, b) { return [a, b]; } },
        y: kind === "spec" && logY ? { distr: 3 } : {},
      },
      series: [
        { label: s.xlabel, value: function (u, v) { return v == null ? "-" : v.toFixed(3); } },
        {
          label: s.ylabel,
          stroke: "#1f5fbf",
          width: 1,
          points: { show: false },
          value: function (u, v) { return fmtA(v); },
        },
      ],
      axes: [
        { label: s.xlabel },
        { label: s.ylabel, size: 72, values: function (u, vals) { return vals.map(fmtTick); } },
      ],
      cursor: {
        drag: { x: true, y: false, setScale: true },
        bind: {
          mousedown: function (u, targ, handle) {
            return function (e) {
              if (e.button !== 0 || e.target !== targ) return;
              if (e.shiftKey) startPan(u, e);
              else handle(e);
            };
          },
        },
      },
      hooks:
        kind === "spec"
          ? {
              draw: [drawMarkers],
              setScale: [
                function (u, key) {
                  if (key === "x" && u._ch) readout(i, u);
                },
              ],
            }
          : {},
    };
    var u = new uPlot(opts, [s.x, ys], el);
    u._lim = lim;
    if (kind === "spec") {
      u._ch = ch;
      var down = null;
      u.over.addEventListener("mousedown", function (e) {
        down = [e.clientX, e.clientY];
      });
      // A double-click resets the zoom: the cursor its first click moved
      // goes back.
      var before = null;
      u.over.addEventListener("dblclick", function () {
        if (before && Date.now() - before.t < 1000) {
          state = before.state;
          before = null;
          refresh();
        }
      });
      u.over.addEventListener("click", function (e) {
        if (!down || Math.abs(e.clientX - down[0]) > 3 || Math.abs(e.clientY - down[1]) > 3) return;
        if (e.shiftKey || e.detail > 1) return;
        before = { t: Date.now(), state: Object.assign({}, state) };
        var r = u.over.getBoundingClientRect();
        var f = u.posToVal(e.clientX - r.left, "x");
        // snapped to the largest point within 4 px
        var l = lineAt(ch, f, (4 * (u.scales.x.max - u.scales.x.min)) / (r.width || 1));
        if (l) f = l[0];
        if (!(f > 0)) return;
        if (state.mode === "sideband") {
          if (e.altKey || e.ctrlKey) state.df = Math.abs(f - state.fc);
          else state.fc = f;
        } else {
          state.mode = "harmonic";
          state.hf = f;
        }
        refresh();
      });
    }
    return u;
  }

  function build() {
    specPlots.forEach(function (p) {
      p.u.destroy();
    });
    specPlots = [];
    D.channels.forEach(function (ch, i) {
      var u = plot(document.getElementById("spec-" + i), ch, i, "spec");
      if (u) specPlots.push({ u: u, i: i });
    });
  }

  // Controls.
  function num(id) {
    var v = parseFloat(document.getElementById(id).value);
    return isFinite(v) ? v : NaN;
  }
  function fromInputs() {
    var m = document.querySelector("input[name=mode]:checked");
    state.mode = m ? m.value : "none";
    state.hf = num("hf");
    state.fc = num("fc");
    state.df = num("sd");
    var k = Math.round(num("sk"));
    state.k = k >= 1 && k <= 20 ? k : 3;
    refresh();
  }
  ["hf", "fc", "sd", "sk"].forEach(function (id) {
    document.getElementById(id).addEventListener("change", fromInputs);
  });
  var radios = document.querySelectorAll("input[name=mode]");
  for (var j = 0; j < radios.length; j++) radios[j].addEventListener("change", fromInputs);
  document.getElementById("reset").addEventListener("click", function () {
    allPlots.concat(specPlots).forEach(function (p) {
      p.u.setScale("x", { min: p.u._lim[0], max: p.u._lim[1] });
    });
  });
  document.getElementById("logy").addEventListener("change", function (e) {
    logY = e.target.checked;
    build();
    refresh();
  });

  // The cursor and spectrum range of the URL hash, parts joined by "&":
  // harmonic=F, sideband=FC,DF[,K], x=LO,HI (Hz).
  function fromHash() {
    var zoom = null;
    decodeURIComponent(location.hash.replace(/^#/, ""))
      .split("&")
      .forEach(function (h) {
        var m = /^harmonic=([0-9.eE+-]+)$/.exec(h);
        if (m && parseFloat(m[1]) > 0) {
          state.mode = "harmonic";
          state.hf = parseFloat(m[1]);
        }
        m = /^sideband=([0-9.eE+-]+),([0-9.eE+-]+)(?:,([0-9]+))?$/.exec(h);
        if (m && parseFloat(m[1]) > 0 && parseFloat(m[2]) > 0) {
          state.mode = "sideband";
          state.fc = parseFloat(m[1]);
          state.df = parseFloat(m[2]);
          if (m[3] && +m[3] >= 1 && +m[3] <= 20) state.k = +m[3];
        }
        m = /^x=([0-9.eE+-]+),([0-9.eE+-]+)$/.exec(h);
        if (m && parseFloat(m[2]) > parseFloat(m[1])) zoom = [parseFloat(m[1]), parseFloat(m[2])];
      });
    if (zoom) {
      specPlots.forEach(function (p) {
        p.u.setScale("x", { min: zoom[0], max: zoom[1] });
      });
    }
  }
  window.addEventListener("hashchange", function () {
    fromHash();
    refresh();
  });

  // Defaults: harmonic fundamental and sideband spacing at the first
  // shaft's 1X.
  var s0 = D.shafts.filter(function (s) {
    return s.hz > 0;
  })[0];
  if (s0) {
    state.hf = s0.hz;
    state.df = s0.hz;
    state.fc = 2 * s0.hz;
  }
  D.channels.forEach(function (ch, i) {
    var u = plot(document.getElementById("wave-" + i), ch, i, "wave");
    if (u) allPlots.push({ u: u });
  });
  build();
  fromHash();
  refresh();
  window.addEventListener("resize", function () {
    allPlots.concat(specPlots).forEach(function (p) {
      var el = p.u.root.parentNode;
      p.u.setSize({ width: Math.max(320, el.clientWidth || 900), height: 280 });
    });
  });
  var n = allPlots.length + specPlots.length;
  status.setAttribute("data-plots", String(n));
  status.setAttribute("data-ready", "1");
  status.textContent =
    n + " interactive plots (drag: zoom, shift+drag: pan, double-click: reset; click a spectrum: cursor)";
})();
