"use strict";
(function () {
  var errors = [];
  window.addEventListener("error", function (e) { errors.push(String(e.message)); });
  var origError = console.error;
  console.error = function () { errors.push(Array.prototype.join.call(arguments, " ")); origError.apply(console, arguments); };

  var data = JSON.parse(document.getElementById("anim-data").textContent);
  var top = document.getElementById("anim-top"), side = document.getElementById("anim-side");
  var slider = document.getElementById("anim-slider"), play = document.getElementById("anim-play");
  var label = document.getElementById("anim-time");
  var frame = 0, timer = null;
  window.crossvalAnimation = { frame: function () { return frame; } };
  if (!data) { play.disabled = true; return; }
  slider.max = String(data.t.length - 1);
  var xs = data.centre.map(function (c) { return c[0]; }), ys = data.centre.map(function (c) { return c[1]; });
  var R = data.R, pad = 1.6 * R;
  var box = { x0: Math.min.apply(null, xs) - pad, x1: Math.max.apply(null, xs) + pad,
              y0: Math.min.apply(null, ys) - pad, y1: Math.max.apply(null, ys) + pad };
  function view(canvas, u0, u1, v0, v1) {
    var s = Math.min(canvas.width / (u1 - u0), canvas.height / (v1 - v0));
    return function (u, v) { return [(u - u0) * s, canvas.height - (v - v0) * s, s]; };
  }
  var colors = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];
  function draw(k) {
    var c = data.centre[k], bobs = data.bobs[k];
    [[top, view(top, box.x0, box.x1, box.y0, box.y1), 1],
     [side, view(side, box.x0, box.x1, -0.2 * R, 2.6 * R), 2]].forEach(function (item) {
      var canvas = item[0], map = item[1], vi = item[2], g = canvas.getContext("2d");
      g.clearRect(0, 0, canvas.width, canvas.height);
      g.strokeStyle = "#bbb"; g.beginPath();
      for (var i = 0; i <= k; i++) { var p = map(data.centre[i][0], data.centre[i][vi] - (vi === 2 ? R : 0)); if (i) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]); }
      g.stroke();
      if (vi === 2) { var a = map(box.x0, 0), b = map(box.x1, 0); g.strokeStyle = "#444"; g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke(); }
      var cc = map(c[0], c[vi]);
      g.strokeStyle = "#333"; g.beginPath(); g.arc(cc[0], cc[1], R * cc[2], 0, 2 * Math.PI); g.stroke();
      bobs.forEach(function (p, j) {
        var bp = map(p[0], p[vi]);
        g.strokeStyle = colors[j]; g.beginPath(); g.moveTo(cc[0], cc[1]); g.lineTo(bp[0], bp[1]); g.stroke();
        g.fillStyle = colors[j]; g.beginPath(); g.arc(bp[0], bp[1], 4, 0, 2 * Math.PI); g.fill();
      });
    });
    label.textContent = "t = " + data.t[k].toFixed(2) + " s (" + data.source + ", " + data.scenario + ")";
  }
  function setFrame(k) { frame = k; slider.value = String(k); draw(k); }
  slider.addEventListener("input", function () { setFrame(parseInt(slider.value, 10)); });
  play.addEventListener("click", function () {
    if (timer) { clearInterval(timer); timer = null; play.textContent = "play"; return; }
    play.textContent = "pause";
    timer = setInterval(function () { setFrame((frame + 1) % data.t.length); }, 40);
  });
  setFrame(0);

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
      out.textContent = JSON.stringify({ errors: errors, figures: figs, frame_before: before, frame_after: frame,
        sections: Array.prototype.map.call(document.querySelectorAll("section[data-section]"), function (s) { return s.id; }) });
      document.body.appendChild(out);
    }, 1000);
  }
})();
