// grnfactory view: the page's controls. Data: window.GRN (built by grnfactory/view/page.py) and the
// Plotly figure window.GRN_FIGURE. The robot is drawn by forward kinematics over its URDF chain
// (the same maths as grnfactory.view.meshes.chain_fk); matrices are 16 numbers, row-major.
(function () {
  "use strict";
  var G = window.GRN, FIG = window.GRN_FIGURE;
  var SUB = 10; // slider steps between two trajectory waypoints (linear in joint space)
  var div = document.getElementById("grn-plot");
  var status = document.getElementById("grn-status");
  var I4 = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
  var sel = { object: "", type: "" };
  var state = { tl: -1, t: 0 };
  var timer = null;

  function mul(A, B) {
    var C = new Array(16);
    for (var i = 0; i < 4; i++)
      for (var j = 0; j < 4; j++) {
        var s = 0;
        for (var k = 0; k < 4; k++) s += A[4 * i + k] * B[4 * k + j];
        C[4 * i + j] = s;
      }
    return C;
  }
  function motion(j, v) {
    var a = j.axis;
    if (j.type === "revolute" || j.type === "continuous") {
      var c = Math.cos(v), s = Math.sin(v), C = 1 - c, x = a[0], y = a[1], z = a[2];
      return [c + x * x * C, x * y * C - z * s, x * z * C + y * s, 0,
              y * x * C + z * s, c + y * y * C, y * z * C - x * s, 0,
              z * x * C - y * s, z * y * C + x * s, c + z * z * C, 0, 0, 0, 0, 1];
    }
    if (j.type === "prismatic") return [1, 0, 0, a[0] * v, 0, 1, 0, a[1] * v, 0, 0, 1, a[2] * v, 0, 0, 0, 1];
    return I4;
  }
  function fk(robot, values) {
    var T = {};
    T[robot.chain.root] = robot.base;
    robot.chain.joints.forEach(function (j) {
      var v = values[j.name] || 0;
      if (j.mimic) v = j.mimic[1] * (values[j.mimic[0]] || 0) + j.mimic[2];
      T[j.child] = mul(mul(T[j.parent], j.origin), motion(j, v));
    });
    return T;
  }
  function apply(M, v, X, Y, Z) {
    for (var p = 0; p < v.length; p += 3) {
      var x = v[p], y = v[p + 1], z = v[p + 2];
      X.push(M[0] * x + M[1] * y + M[2] * z + M[3]);
      Y.push(M[4] * x + M[5] * y + M[6] * z + M[7]);
      Z.push(M[8] * x + M[9] * y + M[10] * z + M[11]);
    }
  }
  function boxLocal(d) {
    var v = [];
    [-1, 1].forEach(function (sz) { [-1, 1].forEach(function (sy) { [-1, 1].forEach(function (sx) {
      v.push(sx * d[0] / 2, sy * d[1] / 2, sz * d[2] / 2);
    }); }); });
    return v;
  }
  function hexToRgb(h) { return [1, 3, 5].map(function (k) { return parseInt(h.substr(k, 2), 16); }); }
  function rhoColour(r) {
    var S = G.colours.rho; r = Math.max(0, Math.min(1, r));
    for (var k = 0; k + 1 < S.length; k++) {
      if (r <= S[k + 1][0]) {
        var t = (r - S[k][0]) / (S[k + 1][0] - S[k][0]), a = hexToRgb(S[k][1]), b = hexToRgb(S[k + 1][1]);
        return "rgb(" + [0, 1, 2].map(function (i) { return Math.round(a[i] * (1 - t) + b[i] * t); }).join(",") + ")";
      }
    }
    return S[S.length - 1][1];
  }

  var movable = G.objects.filter(function (o) { return !o.fixed; });
  var local = {};
  G.objects.forEach(function (o) { local[o.id] = boxLocal(o.dims); });

  function segLength(s) { return Math.max(s.points.length - 1, 0); }
  function total(tl) { return G.timelines[tl].segments.reduce(function (a, s) { return a + segLength(s); }, 0); }

  // robot joint values, object poses and the step text at the current time
  function evaluate() {
    var values = G.robots.map(function (r) { return Object.assign({}, r.home); });
    var poses = {}, attached = {}, text = "";
    G.objects.forEach(function (o) { poses[o.id] = o.pose; });
    if (state.tl >= 0) {
      var segs = G.timelines[state.tl].segments, t = state.t / SUB, acc = 0;
      for (var k = 0; k < segs.length; k++) {
        var s = segs[k], n = segLength(s);
        if (t < acc) break;
        var u = Math.min(t - acc, n);
        if (s.points.length) {
          var i = Math.min(Math.floor(u), n), f = u - i, q0 = s.points[i], q1 = s.points[Math.min(i + 1, n)];
          s.joints.forEach(function (jn, m) { values[s.robot][jn] = q0[m] + (q1[m] - q0[m]) * f; });
        }
        if (s.mode === "pick" && s.rel && u >= s.grasp) attached[s.object] = { robot: s.robot, rel: s.rel };
        if (s.mode === "place" && u >= n) { delete attached[s.object]; poses[s.object] = s.pose; }
        text = s.text;
        acc += n;
        if (t < acc) break;
      }
    }
    var frames = G.robots.map(function (r, ri) { return fk(r, values[ri]); });
    Object.keys(attached).forEach(function (id) {
      var a = attached[id];
      poses[id] = mul(frames[a.robot][G.robots[a.robot].tcp_link], a.rel);
    });
    return { frames: frames, poses: poses, text: text };
  }

  function draw() {
    var ev = evaluate();
    var upd = { x: [], y: [], z: [] }, idx = [];
    G.robots.forEach(function (r, ri) {
      var X = [], Y = [], Z = [];
      r.links.forEach(function (l) { apply(ev.frames[ri][l.link], l.v, X, Y, Z); });
      G.traces.robots.forEach(function (row) { upd.x.push(X); upd.y.push(Y); upd.z.push(Z); idx.push(row[ri]); });
    });
    var X = [], Y = [], Z = [], EX = [], EY = [], EZ = [];
    movable.forEach(function (o) {
      var x = [], y = [], z = [];
      apply(ev.poses[o.id], local[o.id], x, y, z);
      X = X.concat(x); Y = Y.concat(y); Z = Z.concat(z);
      G.box_edges.forEach(function (e) {
        EX.push(x[e[0]], x[e[1]], null); EY.push(y[e[0]], y[e[1]], null); EZ.push(z[e[0]], z[e[1]], null);
      });
    });
    G.traces.movable.forEach(function (ti) { upd.x.push(X); upd.y.push(Y); upd.z.push(Z); idx.push(ti); });
    G.traces.movable_edges.forEach(function (ti) { upd.x.push(EX); upd.y.push(EY); upd.z.push(EZ); idx.push(ti); });
    if (idx.length) Plotly.restyle(div, upd, idx);
    document.getElementById("grn-step").textContent = ev.text;
    var dbg = { tcp: G.robots.map(function (r, ri) { var M = ev.frames[ri][r.tcp_link]; return [M[3], M[7], M[11]]; }),
                objects: {} };
    movable.forEach(function (o) { var M = ev.poses[o.id]; dbg.objects[o.id] = [M[3], M[7], M[11]]; });
    document.getElementById("grn-debug").textContent = JSON.stringify(dbg);
  }

  function noIk(p) {
    if (!sel.object) return false;
    var types = p.objects[sel.object].types;
    if (sel.type) return types[sel.type].ik === false;
    return G.grasp_types.every(function (g) { return types[g].ik === false; });
  }
  function recolour() {
    var upd = { facecolor: [] }, idx = [], rob = { color: [] }, ridx = [];
    var info = [];
    G.panels.forEach(function (p, k) {
      var rho = {};
      if (sel.object) {
        (sel.type ? [sel.type] : G.grasp_types).forEach(function (g) {
          var r = p.objects[sel.object].types[g].rho;
          Object.keys(r).forEach(function (id) { rho[id] = Math.max(rho[id] || 0, r[id]); });
        });
      }
      var fc = [], mc = [];
      G.objects.forEach(function (o) {
        var c;
        if (o.fixed) c = (o.id in rho && o.kind !== "base") ? rhoColour(rho[o.id]) : o.colour;
        else if (o.id === sel.object) c = G.colours.target;
        else if (o.id in rho) c = rhoColour(rho[o.id]);
        else c = G.colours.classes[p.objects[o.id].cls];
        for (var f = 0; f < 12; f++) (o.fixed ? fc : mc).push(c);
      });
      upd.facecolor.push(fc, mc); idx.push(G.traces.fixed[k], G.traces.movable[k]);
      var red = noIk(p);
      G.traces.robots[k].forEach(function (ti) { rob.color.push(red ? G.colours.robot_no_ik : G.colours.robot); ridx.push(ti); });
      if (sel.object) {
        var obs = Object.keys(rho).sort(function (a, b) { return rho[b] - rho[a]; }).map(function (id) {
          return id + " ρ=" + rho[id].toFixed(2);
        });
        info.push("<h4>" + p.kind + "</h4>" + p.objects[sel.object].info +
          "<br><i>obstructors" + (sel.type ? " (" + sel.type + ")" : " (max over types)") + ":</i> " +
          (obs.length ? obs.join(", ") : "none") + (red ? "<br><b style='color:#e41a1c'>no IK solution: robot drawn red</b>" : ""));
      }
    });
    Plotly.restyle(div, upd, idx);
    if (ridx.length) Plotly.restyle(div, rob, ridx);
    document.getElementById("grn-info").innerHTML = sel.object ? info.join("<hr>") :
      "Select an object (or click a box) to see its record and its obstructors.";
  }

  var slider = document.getElementById("grn-slider"), play = document.getElementById("grn-play");
  function setTimeline(tl) {
    state.tl = tl; state.t = 0;
    slider.max = tl >= 0 ? total(tl) * SUB : 0; slider.value = 0;
    draw();
  }
  function stop() { if (timer) { clearInterval(timer); timer = null; } play.textContent = "▶ play"; }
  play.addEventListener("click", function () {
    if (timer) return stop();
    if (state.tl < 0 && G.timelines.length) { document.getElementById("grn-traj").value = "0"; setTimeline(0); }
    if (state.tl < 0) return;
    if (+slider.value >= +slider.max) { state.t = 0; slider.value = 0; }
    play.textContent = "❚❚ pause";
    timer = setInterval(function () {
      if (+slider.value >= +slider.max) return stop();
      slider.value = +slider.value + 1; state.t = +slider.value; draw();
    }, 40);
  });
  slider.addEventListener("input", function () { state.t = +slider.value; draw(); });
  document.getElementById("grn-traj").addEventListener("change", function (e) { stop(); setTimeline(+e.target.value); });
  document.getElementById("grn-object").addEventListener("change", function (e) { sel.object = e.target.value; recolour(); });
  document.getElementById("grn-type").addEventListener("change", function (e) { sel.type = e.target.value; recolour(); });

  function fromHash() {
    var h = {}, any = false;
    (location.hash || "").replace(/^#/, "").split("&").forEach(function (kv) {
      var p = kv.split("="); if (p[0]) { h[p[0]] = decodeURIComponent(p[1] || ""); any = true; }
    });
    if (h.object !== undefined) { sel.object = h.object; document.getElementById("grn-object").value = h.object; }
    if (h.type !== undefined) { sel.type = h.type; document.getElementById("grn-type").value = h.type; }
    if (h.traj !== undefined && +h.traj < G.timelines.length) {
      document.getElementById("grn-traj").value = h.traj; setTimeline(+h.traj);
      if (h.t !== undefined) { slider.value = h.t === "end" ? slider.max : +h.t; state.t = +slider.value; }
    }
    return any;
  }

  var syncing = false;
  function wire() {
    div.on("plotly_click", function (ev) {
      var pt = ev.points && ev.points[0];
      if (!pt || G.traces.movable.indexOf(pt.curveNumber) < 0) return;
      var o = movable[Math.floor(pt.pointNumber / 8)];
      if (!o) return;
      sel.object = o.id; document.getElementById("grn-object").value = o.id; recolour();
    });
    div.on("plotly_relayout", function (ev) {
      if (syncing || G.panels.length < 2) return;
      var key = Object.keys(ev).filter(function (k) { return /^scene\d*\.camera$/.test(k); })[0];
      if (!key) return;
      var upd = {};
      G.panels.forEach(function (p, k) { var name = k ? "scene" + (k + 1) : "scene"; if (name + ".camera" !== key) upd[name + ".camera"] = ev[key]; });
      syncing = true;
      Plotly.relayout(div, upd).then(function () { syncing = false; });
    });
  }

  status.dataset.scriptMs = String(Math.round(performance.now()));  // page parsed, bundle and data loaded
  Plotly.newPlot(div, FIG.data, FIG.layout, { displaylogo: false, responsive: true }).then(function () {
    wire();
    // the figure already shows the robot at home and every box in its label colour: restyle (a full
    // WebGL redraw of every panel) only when the address asks for another state
    if (fromHash()) { draw(); recolour(); }
    requestAnimationFrame(function () {
      requestAnimationFrame(function () {
        status.dataset.renderMs = String(Math.round(performance.now()));
        status.dataset.errors = String(window.GRN_ERRORS.length);
        status.dataset.ready = "1";
        if (window.GRN_ERRORS.length) {
          var e = document.getElementById("grn-error"); e.hidden = false; e.textContent = window.GRN_ERRORS.join("\n");
        }
      });
    });
  });
})();
