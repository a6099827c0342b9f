"use strict";
(function () {
  var errors = [];
  window.addEventListener("error", function (e) { errors.push(String(e.message)); });
  var origError = console.error;
  console.error = function () { errors.push(Array.prototype.join.call(arguments, " ")); origError.apply(console, arguments); };

  var data = JSON.parse(document.getElementById("anim-data").textContent);  // REF: data.reference
  var top = document.getElementById("anim-top"), side = document.getElementById("anim-side");
  var slider = document.getElementById("anim-slider"), play = document.getElementById("anim-play");
  var label = document.getElementById("anim-time");
  var pickScenario = document.getElementById("anim-scenario"), pickModel = document.getElementById("anim-model");
  var frame = 0, timer = null, sc = null, model = null, REF = data && data.reference;
  window.crossvalAnimation = { frame: function () { return frame; } };
  if (!data) { play.disabled = true; return; }
  Object.keys(data.scenarios).forEach(function (n) { pickScenario.add(new Option(n, n, n === data.default, n === data.default)); });
  var bobColors = ["#8c564b", "#e377c2", "#bcbd22", "#17becf"];  // figures.py's COORD_COLOURS: no model's
  var M = { l: 54, r: 10, t: 10, b: 30 };  // margins for the axes
  function niceStep(span) { var s = Math.pow(10, Math.floor(Math.log10(span / 4))); return [1, 2, 5, 10].map(function (k) { return k * s; }).filter(function (v) { return span / v <= 6; })[0] || s * 10; }
  function view(canvas, u0, u1, v0, v1) {
    var w = canvas.width - M.l - M.r, h = canvas.height - M.t - M.b;
    var s = Math.min(w / (u1 - u0), h / (v1 - v0));
    var map = function (u, v) { return [M.l + (u - u0) * s, M.t + h - (v - v0) * s, s]; };
    map.box = [u0, u0 + w / s, v0, v0 + h / s];
    return map;
  }
  function axes(g, map, uName, vName) {
    var b = map.box, su = niceStep(b[1] - b[0]), sv = niceStep(b[3] - b[2]);
    g.strokeStyle = "#ddd"; g.fillStyle = "#333"; g.font = "10px sans-serif"; g.lineWidth = 1;
    for (var u = Math.ceil(b[0] / su) * su; u <= b[1]; u += su) { var p = map(u, b[2]), q = map(u, b[3]); g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke(); g.fillText(+u.toFixed(3) + "", p[0] - 8, p[1] + 12); }
    for (var v = Math.ceil(b[2] / sv) * sv; v <= b[3]; v += sv) { var p2 = map(b[0], v), q2 = map(b[1], v); g.beginPath(); g.moveTo(p2[0], p2[1]); g.lineTo(q2[0], q2[1]); g.stroke(); g.fillText(+v.toFixed(3) + "", 22, p2[1] + 3); }
    g.fillText(uName + " (m)", map(b[1], b[2])[0] - 34, map(b[1], b[2])[1] + 24);
    g.save(); g.translate(10, M.t + 40); g.rotate(-Math.PI / 2); g.fillText(vName + " (m)", -30, 0); g.restore();
  }
  function robot(g, map, m, k, vi, faded) {
    var c = m.centre[k], cc = map(c[0], c[vi]);
    g.lineWidth = faded ? 3 : 1.5;
    g.strokeStyle = faded ? "#ccc" : "#222"; g.beginPath(); g.arc(cc[0], cc[1], sc.R * cc[2], 0, 2 * Math.PI); g.stroke();
    m.bobs[k].forEach(function (p, j) {
      var bp = map(p[0], p[vi]);
      g.strokeStyle = faded ? "#ccc" : bobColors[j]; g.beginPath(); g.moveTo(cc[0], cc[1]); g.lineTo(bp[0], bp[1]); g.stroke();
      g.fillStyle = faded ? "#bbb" : bobColors[j]; g.beginPath(); g.arc(bp[0], bp[1], faded ? 6 : 4, 0, 2 * Math.PI); g.fill();
    });
  }
  function draw(k) {
    var R = sc.R, pad = 1.4 * R, all = [];
    Object.keys(sc.models).forEach(function (n) { all = all.concat(sc.models[n].centre); });
    var xs = all.map(function (c) { return c[0]; }), ys = all.map(function (c) { return c[1]; });
    var x0 = Math.min.apply(null, xs) - pad, x1 = Math.max.apply(null, xs) + pad;
    var y0 = Math.min.apply(null, ys) - pad, y1 = Math.max.apply(null, ys) + pad;
    [[top, view(top, x0, x1, y0, y1), 1, "y"], [side, view(side, x0, x1, -0.1 * R, 2.5 * R), 2, "z"]].forEach(function (item) {
      var canvas = item[0], map = item[1], vi = item[2], g = canvas.getContext("2d");
      g.clearRect(0, 0, canvas.width, canvas.height);
      axes(g, map, "x", item[3]);
      var m = sc.models[model];
      g.strokeStyle = data.colors[model] || "#888"; g.lineWidth = 1; g.beginPath();
      for (var i = 0; i <= k; i++) { var p = map(m.centre[i][0], m.centre[i][vi] - (vi === 2 ? R : 0)); if (i) { g.lineTo(p[0], p[1]); } else { g.moveTo(p[0], p[1]); } }
      g.stroke();
      if (vi === 2) { var a = map(x0, 0), b = map(x1, 0); g.strokeStyle = "#444"; g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke(); }
      if (model !== REF && sc.models[REF]) { robot(g, map, sc.models[REF], k, vi, true); }
      robot(g, map, m, k, vi, false);
    });
    label.textContent = "t = " + sc.t[k].toFixed(2) + " s (" + model + (model !== REF ? " over the reference" : "") + ", " + pickScenario.value + ")";
  }
  function setFrame(k) { frame = k; slider.value = String(k); draw(k); }
  function setScenario() {
    sc = data.scenarios[pickScenario.value];
    var keep = model;
    while (pickModel.options.length) { pickModel.remove(0); }
    Object.keys(sc.models).forEach(function (n) { pickModel.add(new Option(n, n)); });
    model = sc.models[keep] ? keep : Object.keys(sc.models)[0];
    pickModel.value = model;
    slider.max = String(sc.t.length - 1);
    setFrame(Math.min(frame, sc.t.length - 1));
  }
  pickScenario.addEventListener("change", setScenario);
  pickModel.addEventListener("change", function () { model = pickModel.value; setFrame(frame); });
  slider.addEventListener("input", function () { setFrame(parseInt(slider.value, 10)); });
  play.addEventListener("click", function () {
    if (timer) { clearInterval(timer); timer = null; play.textContent = "play"; return; }
    play.textContent = "pause";
    timer = setInterval(function () { setFrame((frame + 1) % sc.t.length); }, 40);
  });
  setScenario();
  window.crossvalAnimation.select = function (s, m) { pickScenario.value = s; setScenario(); pickModel.value = m; model = m; setFrame(frame); };

  // Self-test for the browser test (report opened with #selftest): sizes of every figure and
  // canvas, the animation advancing when played, and any console error, written into the page.
  if (location.hash === "#selftest") {
    var before = frame;
    play.click();
    setTimeout(function () {
      var figs = Array.prototype.map.call(document.querySelectorAll("[data-figure] svg, canvas"), function (el) {
        var r = el.getBoundingClientRect();
        var f = { w: r.width, h: r.height, what: el.closest("[data-figure]") ? el.closest("[data-figure]").getAttribute("data-figure") : el.id };
        if (el.tagName.toLowerCase() === "svg") {
          // text kept as text, an alt text, and no legend over any axes area (ids set in figures.py)
          f.texts = el.querySelectorAll("text").length;
          f.label = el.getAttribute("aria-label") || "";
          f.overlaps = [];
          var axes = el.querySelectorAll("[id^='cv-axes-']"), legends = el.querySelectorAll("[id^='cv-legend-']");
          f.legends = legends.length;
          // the smallest text on screen, in pt (1 CSS px = 0.75 pt): each text's font size in the
          // SVG's units scaled by the rendered width over the viewBox's width
          var vb = el.viewBox && el.viewBox.baseVal, scale = vb && vb.width ? r.width / vb.width : 1;
          f.min_font_pt = Math.min.apply(null, Array.prototype.map.call(el.querySelectorAll("text"), function (t) {
            return parseFloat(getComputedStyle(t).fontSize) * scale * 0.75;
          }).concat([1e9]));
          Array.prototype.forEach.call(legends, function (lg) {
            var a = lg.getBoundingClientRect();
            Array.prototype.forEach.call(axes, function (ax) {
              var b = ax.getBoundingClientRect();
              var w = Math.min(a.right, b.right) - Math.max(a.left, b.left), h = Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top);
              if (w > 1 && h > 1) { f.overlaps.push(lg.id + " over " + ax.id); }
            });
          });
        }
        return f;
      });
      var out = document.createElement("pre");
      out.id = "selftest";
      var scenarioNames = Array.prototype.map.call(pickScenario.options, function (o) { return o.value; });
      var modelNames = Array.prototype.map.call(pickModel.options, function (o) { return o.value; });
      var last = scenarioNames[scenarioNames.length - 1], lastModel = modelNames[modelNames.length - 1];
      window.crossvalAnimation.select(last, lastModel);
      var shown = label.textContent;
      out.textContent = JSON.stringify({ errors: errors, figures: figs, frame_before: before, frame_after: frame,
        anim_scenarios: scenarioNames, anim_models: modelNames, anim_label_after_select: shown,
        sections: Array.prototype.map.call(document.querySelectorAll("section[data-section]"), function (s) { return s.id; }) });
      document.body.appendChild(out);
    }, 1000);
  }
})();
