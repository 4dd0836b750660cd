(function () {
"use strict";
var D = JSON.parse(document.getElementById("run-data").textContent);
var $ = function (id) { return document.getElementById(id); };
var n = D.frames.length, R = D.ids.length, svg = $("map");
var plots = Array.prototype.slice.call(document.querySelectorAll("svg.plot"));
if (!svg) { return; }
var NS = svg.namespaceURI;
function make(name, attrs, parent) {
  var e = document.createElementNS(NS, name);
  for (var k in attrs) { e.setAttribute(k, attrs[k]); }
  if (parent) { parent.appendChild(e); }
  return e;
}
function colour(i) { return "hsl(" + ((i * 137.508) % 360).toFixed(1) + ",65%,42%)"; }

/* zoom and pan */
var vb0 = svg.getAttribute("viewBox").split(" ").map(Number), vb = vb0.slice(), drag = null, dragged = false;
function setVB() { svg.setAttribute("viewBox", vb.join(" ")); }
function toMap(ev) {
  var p = svg.createSVGPoint(); p.x = ev.clientX; p.y = ev.clientY;
  return p.matrixTransform(svg.getScreenCTM().inverse());
}
svg.addEventListener("wheel", function (ev) {
  ev.preventDefault();
  var p = toMap(ev), k = ev.deltaY < 0 ? 1 / 1.25 : 1.25;
  vb = [p.x - (p.x - vb[0]) * k, p.y - (p.y - vb[1]) * k, vb[2] * k, vb[3] * k]; setVB();
}, {passive: false});
svg.addEventListener("pointerdown", function (ev) {
  drag = {x: ev.clientX, y: ev.clientY, vb: vb.slice(), s: 1 / svg.getScreenCTM().a}; dragged = false;
});
window.addEventListener("pointermove", function (ev) {
  if (!drag) { return; }
  var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > 4) { dragged = true; }
  if (dragged) { vb[0] = drag.vb[0] - dx * drag.s; vb[1] = drag.vb[1] - dy * drag.s; setVB(); }
});
window.addEventListener("pointerup", function () { drag = null; });
svg.addEventListener("dblclick", function () { vb = vb0.slice(); setVB(); });
if (!n) { return; }

/* where a robot is drawn: a vertex of the roadmap, or (fence) millimetres along a line */
var L = D.line || null, NAV = D.mission === "navigate", AREA = D.mission === "area-patrol";
function X(v) { return L ? L.x0 + (L.x1 - L.x0) * v / 1000 / L.len : D.xs[v]; }
function Y(v, k) { return L ? L.y + L.lane * k : D.ys[v]; }
function posName(v) { return L ? (v / 1000).toFixed(3) + " m" : D.vid[v]; }
if (!D.start) { D.start = D.ids.map(function () { return -1; }); D.goal = D.start; D.startv = D.ids.map(function () { return null; }); D.goalv = D.startv; }

/* robots */
var gRobots = $("robots"), gTrail = $("trail"), gGoals = $("goals"), gMarks = $("marks");
var gOver = make("g", {id: "overlay"}), circles = [], shown = [], i, f;
svg.insertBefore(gOver, gTrail);
for (i = 0; i < R; i++) {
  var c = make("circle", {r: D.r, fill: colour(i), "class": "robot", "data-i": i, "stroke-width": D.r * 0.25}, gRobots);
  make("title", {}, c).textContent = "robot " + D.ids[i];
  c.style.display = "none"; circles.push(c); shown.push(false);
}
var onRoad = [], moved = [], entered = [];
for (i = 0; i < R; i++) { entered.push(n); }
for (f = 0; f < n; f++) {
  var a = D.frames[f], b = f ? D.frames[f - 1] : null, on = 0, mv = 0;
  for (i = 0; i < R; i++) {
    if (a[i] >= 0) { on++; if (entered[i] === n) { entered[i] = f; } if (b && b[i] >= 0 && b[i] !== a[i]) { mv++; } }
  }
  onRoad.push(on); moved.push(mv);
}
/* the patrol cycle, events and losses (area patrol) */
if (D.cycle && D.cycle.length > 1) {
  var cd = "";
  D.cycle.forEach(function (v, k) { cd += (k ? "L" : "M") + D.xs[v].toFixed(1) + " " + D.ys[v].toFixed(1); });
  make("path", {d: cd + "Z", "class": "cycle", "stroke-width": D.r * 0.4, "stroke-dasharray": D.r * 0.9 + " " + D.r * 0.4}, gOver);
}
var eventMarks = (D.events || []).map(function (e, k) {
  var x = D.xs[e.v], y = D.ys[e.v], s = D.r * 1.6, d = "", j;
  for (j = 0; j < 10; j++) {
    var rr = j % 2 ? s * 0.45 : s, an = Math.PI * j / 5 - Math.PI / 2;
    d += (j ? "L" : "M") + (x + rr * Math.cos(an)).toFixed(1) + " " + (y + rr * Math.sin(an)).toFixed(1);
  }
  var m = make("path", {d: d + "Z", "class": "event"}, gOver);
  make("title", {}, m).textContent = "event " + (k + 1) + " (" + e.kind + ") at " + D.vid[e.v] + ", frames " + e.f0 + " to " + e.f1;
  return m;
});
var lossMarks = (D.losses || []).map(function (l) {
  var g = make("g", {"class": "loss"}, gOver); g.style.display = "none"; return g;
});
function drawLosses(f0) {
  (D.losses || []).forEach(function (l, k) {
    var g = lossMarks[k], h = Math.max(0, l.f - 1), v = D.frames[Math.min(h, n - 1)][l.i];
    while (v < 0 && h > 0) { h--; v = D.frames[h][l.i]; }
    if (f0 < l.f || v < 0) { g.style.display = "none"; return; }
    if (!g.firstChild) {
      var x = X(v), y = Y(v, l.i), s = D.r * 1.3;
      make("path", {d: "M" + (x - s) + " " + (y - s) + "L" + (x + s) + " " + (y + s) + "M" + (x - s) + " " + (y + s) + "L" + (x + s) + " " + (y - s), "stroke-width": D.r * 0.4}, g);
      make("title", {}, g).textContent = "robot " + D.ids[l.i] + " lost at frame " + l.f;
    }
    g.style.display = "";
  });
}
/* entry queues (navigate): robots not on the roadmap yet, counted at their start vertex */
var gQueue = make("g", {"class": "queues"}, gOver);
function drawQueues(f0) {
  while (gQueue.firstChild) { gQueue.removeChild(gQueue.firstChild); }
  var at = {}, q = 0;
  for (var k = 0; k < R; k++) {
    if (f0 < entered[k] && D.start[k] >= 0) { at[D.start[k]] = (at[D.start[k]] || 0) + 1; q++; }
  }
  for (var v in at) {
    var x = D.xs[v], y = D.ys[v], s = D.r * 1.1;
    make("rect", {x: x - s, y: y - s * 2.6, width: 2 * s, height: 1.7 * s, rx: s * 0.4}, gQueue);
    make("text", {x: x, y: y - s * 1.3, "font-size": s * 1.4, "text-anchor": "middle"}, gQueue).textContent = at[v];
  }
  return q;
}

var t = 0, shownFrame = -1, playing = false, last = 0, sel = -1;
var slider = $("slider"), speed = $("speed"), playBtn = $("play"), pick = $("robot");
function place(tt) {
  var f0 = Math.floor(tt), s = tt - f0, A = D.frames[f0], B = f0 + 1 < n ? D.frames[f0 + 1] : null;
  for (var k = 0; k < R; k++) {
    var v = A[k], c = circles[k];
    if (v < 0) { if (shown[k]) { c.style.display = "none"; shown[k] = false; } continue; }
    var x = X(v), y = Y(v, k);
    if (B && s > 0 && B[k] >= 0) { x += (X(B[k]) - x) * s; y += (Y(B[k], k) - y) * s; }
    c.setAttribute("cx", x.toFixed(1)); c.setAttribute("cy", y.toFixed(1));
    if (!shown[k]) { c.style.display = ""; shown[k] = true; }
  }
}
function vertexName(v) { return v >= 0 ? posName(v) : (L ? "off the fence" : "off the roadmap"); }
/* the drawn state, for a reader of the DOM: every robot's frame value and drawn centre */
function publish(f0) {
  var pos = [];
  for (var k = 0; k < R; k++) {
    var c = circles[k], v = D.frames[f0][k];
    c.setAttribute("data-v", v >= 0 ? posName(v) : "");
    pos.push(shown[k] ? [D.ids[k], L ? v : D.vid[v], +c.getAttribute("cx"), +c.getAttribute("cy")] : [D.ids[k], null, null, null]);
  }
  $("drawn").textContent = JSON.stringify({frame: f0, cycle: D.cycles[f0], robots: pos});
}
function frameChanged(f0) {
  shownFrame = f0; slider.value = f0;
  var extra = "", stops = 0, k;
  if (NAV) {
    var prevF = f0 ? D.frames[f0 - 1] : null;
    for (k = 0; k < R; k++) {
      var v = D.frames[f0][k], stop = !!prevF && v >= 0 && prevF[k] === v && v !== D.goal[k];
      circles[k].classList.toggle("stop", stop); if (stop) { stops++; }
    }
    extra = "  \u00b7  queued " + drawQueues(f0) + "  \u00b7  stopped " + stops +
      (D.enf && D.enf[f0] !== null && D.enf[f0] !== undefined ? "  \u00b7  enforcements " + D.enf[f0] : "");
  }
  eventMarks.forEach(function (m, j) { m.classList.toggle("on", f0 >= D.events[j].f0 && f0 <= D.events[j].f1); });
  drawLosses(f0);
  var when = D.times ? "time " + D.times[f0].toFixed(1) + (L ? " s" : "") : "cycle " + D.cycles[f0];
  $("status").textContent = when + "  (frame " + (f0 + 1) + " of " + n + ")  \u00b7  " + (L ? "on the fence " : "on the roadmap ") +
    onRoad[f0] + "  \u00b7  moved " + moved[f0] + extra;
  var mc = D.cycles[f0] - D.moff;
  plots.forEach(function (p) {
    var c0 = +p.dataset.c0, c1 = +p.dataset.c1, l = +p.dataset.left, w = +p.dataset.width;
    var x = l + Math.max(0, Math.min(1, (mc - c0) / (c1 - c0))) * w;
    var cur = p.querySelector(".cursor"); cur.setAttribute("x1", x); cur.setAttribute("x2", x);
    cur.style.display = mc < c0 || mc > c1 ? "none" : "";
  });
  drawTrail(f0);
}
function render() {
  place(t);
  var f0 = Math.floor(t);
  if (f0 !== shownFrame) { frameChanged(f0); }
  if (t === f0) { publish(f0); }
}
function seek(f0) { t = Math.max(0, Math.min(n - 1, f0)); render(); }
function setPlaying(on) {
  playing = on; playBtn.innerHTML = on ? "&#10074;&#10074; pause" : "&#9654; play";
  if (on) { if (t >= n - 1) { t = D.first || 0; } last = performance.now(); requestAnimationFrame(tick); }
}
function tick(now) {
  if (!playing) { return; }
  t += (now - last) / 1000 * (+speed.value); last = now;
  if (t >= n - 1) { t = n - 1; render(); setPlaying(false); return; }
  render(); requestAnimationFrame(tick);
}

/* the selected robot: start, goal and path */
function pathD(k, upto) {
  var d = "", pen = false;
  for (var g = 0; g <= upto; g++) {
    var v = D.frames[g][k];
    if (v < 0) { pen = false; continue; }
    d += (pen ? "L" : "M") + X(v).toFixed(1) + " " + Y(v, k).toFixed(1); pen = true;
  }
  return d;
}
function drawTrail(f0) {
  while (gTrail.firstChild) { gTrail.removeChild(gTrail.firstChild); }
  if (sel < 0) { return; }
  var w = D.r * 0.35, col = colour(sel);
  make("path", {d: pathD(sel, n - 1), fill: "none", stroke: col, "stroke-width": w, "stroke-dasharray": w * 2 + " " + w * 2, opacity: 0.45}, gTrail);
  make("path", {d: pathD(sel, f0), fill: "none", stroke: col, "stroke-width": w * 1.6, opacity: 0.85}, gTrail);
  var text = "robot " + D.ids[sel] + ": start " + (D.startv[sel] === null ? "?" : D.startv[sel]) +
    ", goal " + (D.goalv[sel] === null ? "?" : D.goalv[sel]) + ", now " + vertexName(D.frames[f0][sel]);
  var info = D.info ? D.info[sel] : null;
  if (info) { for (var key in info) { text += ", " + key + " " + (info[key] === "" ? "-" : info[key]); } }
  $("robotinfo").textContent = text;
}
function goalMark(k, size, parent, width) {
  var v = D.goal[k]; if (v < 0) { return; }
  var x = D.xs[v], y = D.ys[v], col = colour(k);
  var g = make("g", {stroke: col, "stroke-width": width, fill: "none"}, parent);
  make("path", {d: "M" + (x - size) + " " + (y - size) + "L" + (x + size) + " " + (y + size) +
    "M" + (x - size) + " " + (y + size) + "L" + (x + size) + " " + (y - size)}, g);
  make("title", {}, g).textContent = "goal of robot " + D.ids[k];
  return g;
}
function select(k) {
  if (sel >= 0) { circles[sel].classList.remove("sel"); }
  sel = k; pick.value = k;
  while (gMarks.firstChild) { gMarks.removeChild(gMarks.firstChild); }
  if (k < 0) { drawTrail(shownFrame); $("robotinfo").textContent = "Click a robot, or pick one, to see its goal and its path."; return; }
  circles[k].classList.add("sel"); gRobots.appendChild(circles[k]);
  var r = D.r, col = colour(k), s = D.start[k];
  if (D.goal[k] >= 0) {
    make("circle", {cx: D.xs[D.goal[k]], cy: D.ys[D.goal[k]], r: r * 1.7, fill: "none", stroke: col, "stroke-width": r * 0.35}, gMarks);
    goalMark(k, r * 0.8, gMarks, r * 0.3);
  }
  if (s >= 0) {
    make("rect", {x: D.xs[s] - r * 1.3, y: D.ys[s] - r * 1.3, width: r * 2.6, height: r * 2.6, fill: "none", stroke: col, "stroke-width": r * 0.25, "stroke-dasharray": r * 0.6}, gMarks);
  }
  drawTrail(shownFrame);
}
for (i = 0; i < R; i++) {
  var o = document.createElement("option"); o.value = i; o.textContent = D.ids[i]; pick.appendChild(o);
}
pick.addEventListener("change", function () { select(+pick.value); });
gRobots.addEventListener("click", function (ev) {
  if (dragged) { return; }
  var k = ev.target.getAttribute("data-i"); if (k !== null) { select(+k === sel ? -1 : +k); }
});
$("allgoals").addEventListener("change", function (ev) {
  while (gGoals.firstChild) { gGoals.removeChild(gGoals.firstChild); }
  if (ev.target.checked) { for (var k = 0; k < R; k++) { goalMark(k, D.r * 0.6, gGoals, D.r * 0.25); } }
});

/* controls */
playBtn.addEventListener("click", function () { setPlaying(!playing); });
$("prev").addEventListener("click", function () { setPlaying(false); seek(Math.ceil(t) - 1); });
$("next").addEventListener("click", function () { setPlaying(false); seek(Math.floor(t) + 1); });
slider.addEventListener("input", function () { seek(+slider.value); });
document.addEventListener("keydown", function (ev) {
  var tag = ev.target.tagName;
  if (tag === "SELECT" || tag === "INPUT" || tag === "BUTTON" && (ev.key === " " || ev.key === "Enter")) { return; }
  if (ev.key === " ") { ev.preventDefault(); setPlaying(!playing); }
  else if (ev.key === "ArrowRight") { ev.preventDefault(); setPlaying(false); seek(Math.floor(t) + 1); }
  else if (ev.key === "ArrowLeft") { ev.preventDefault(); setPlaying(false); seek(Math.ceil(t) - 1); }
  else if (ev.key === "Home") { seek(0); } else if (ev.key === "End") { seek(n - 1); }
});
plots.forEach(function (p) {
  p.addEventListener("click", function (ev) {
    var box = p.getBoundingClientRect(), vw = +p.dataset.vw, x = (ev.clientX - box.left) / box.width * vw;
    var c = +p.dataset.c0 + (x - +p.dataset.left) / +p.dataset.width * (+p.dataset.c1 - +p.dataset.c0);
    setPlaying(false); seek(Math.round(c + D.moff - D.cycles[0]));
  });
});
/* the start: #frame=F, or the first frame with robots; #step=K then steps on K times */
var m = /frame=(\d+)/.exec(location.hash);
seek(m ? +m[1] : (D.first || 0));
var st = /step=(\d+)/.exec(location.hash);
for (var j = 0; st && j < +st[1]; j++) { $("next").click(); }
var rs = /robot=(\d+)/.exec(location.hash);
if (rs && +rs[1] < R) { select(+rs[1]); }
})();
