// report.html's replay and plot cursors (inlined by crates/pipeline/src/html_report.rs; the data
// format is described in crates/pipeline/src/replay.rs). No libraries, no network.
(function () {
  'use strict';
  var body = document.body;
  var lines = document.getElementById('replay-data').textContent.split('\n').filter(function (line) {
    return line.trim().length > 0;
  });
  var header = JSON.parse(lines[0]);
  var frames = lines.slice(1).map(function (line) { return JSON.parse(line); });
  body.setAttribute('data-frames', String(frames.length));
  var canvas = document.getElementById('replay');
  var ctx = canvas.getContext('2d');
  var scrub = document.getElementById('scrub');
  var clock = document.getElementById('clock');
  var play = document.getElementById('play');
  var rate = document.getElementById('rate');
  var zoom = document.getElementById('zoom');
  var status = document.getElementById('status');
  var W = canvas.width, H = canvas.height;

  // Map bounds, for the whole-map view.
  var minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
  header.lanes.forEach(function (line) {
    for (var i = 0; i + 1 < line.length; i += 2) {
      minX = Math.min(minX, line[i]); maxX = Math.max(maxX, line[i]);
      minY = Math.min(minY, line[i + 1]); maxY = Math.max(maxY, line[i + 1]);
    }
  });

  // Plot cursors: one vertical line per SVG plot, placed from the plot's data-* time mapping.
  var cursors = Array.prototype.map.call(document.querySelectorAll('svg.plot'), function (svg) {
    var line = document.createElementNS('http://www.w3.org/2000/svg', 'line');
    line.setAttribute('y1', '26');
    line.setAttribute('y2', String(Number(svg.getAttribute('height')) - 34));
    line.setAttribute('stroke', '#444');
    line.setAttribute('stroke-width', '1');
    line.setAttribute('opacity', '0.7');
    svg.appendChild(line);
    return {
      line: line,
      t1: Number(svg.getAttribute('data-t1')),
      x0: Number(svg.getAttribute('data-x0')),
      x1: Number(svg.getAttribute('data-x1'))
    };
  });

  var index = Math.min(frames.length - 1, 100);
  var playing = false;
  var simTime = frames.length ? frames[index].t : 0;
  var lastWall = null;
  scrub.max = String(Math.max(0, frames.length - 1));
  scrub.value = String(index);

  function view(frame) {
    var scale = Number(zoom.value);
    if (scale <= 0 || !frame) {
      scale = Math.min(W / (maxX - minX + 20), H / (maxY - minY + 20));
      return { cx: (minX + maxX) / 2, cy: (minY + maxY) / 2, s: scale };
    }
    return { cx: frame.e[0], cy: frame.e[1], s: scale };
  }

  function polyline(v, points, start) {
    ctx.beginPath();
    for (var i = start; i + 1 < points.length; i += 2) {
      var x = (points[i] - v.cx) * v.s + W / 2, y = H / 2 - (points[i + 1] - v.cy) * v.s;
      if (i === start) { ctx.moveTo(x, y); } else { ctx.lineTo(x, y); }
    }
    ctx.stroke();
  }

  function box(v, x, y, heading, length, width, fill) {
    ctx.save();
    ctx.translate((x - v.cx) * v.s + W / 2, H / 2 - (y - v.cy) * v.s);
    ctx.rotate(-heading);
    ctx.fillStyle = fill;
    var l = Math.max(length * v.s, 3), w = Math.max(width * v.s, 2);
    ctx.fillRect(-l / 2, -w / 2, l, w);
    ctx.fillStyle = 'rgba(255,255,255,0.8)';
    ctx.fillRect(l / 2 - Math.max(l * 0.15, 1), -w / 2, Math.max(l * 0.15, 1), w);
    ctx.restore();
  }

  function drawInset(frame) {
    if (!frame.m) { return; }
    var size = 170, x0 = W - size - 10, y0 = H - size - 10, cx = x0 + size / 2, cy = y0 + size / 2;
    ctx.fillStyle = 'rgba(0,0,0,0.65)';
    ctx.fillRect(x0, y0, size, size);
    ctx.strokeStyle = 'rgba(255,255,255,0.25)';
    ctx.beginPath();
    ctx.moveTo(x0, cy); ctx.lineTo(x0 + size, cy); ctx.moveTo(cx, y0); ctx.lineTo(cx, y0 + size);
    ctx.stroke();
    ctx.strokeRect(cx - 10, cy - 10, 20, 20);
    ctx.fillStyle = '#ffb000';
    var k = frame.k || [];
    for (var i = 0; i + 1 < k.length; i += 2) {
      ctx.fillRect(cx + Math.max(-size / 2, Math.min(size / 2, k[i])) - 1, cy - Math.max(-size / 2, Math.min(size / 2, k[i + 1])) - 1, 3, 3);
    }
    // No ground-truth mark here: the estimate is up to a localization period older than the
    // frame, so the ego has moved metres since (the error plot below scores the estimate).
    ctx.lineWidth = 1;
    ctx.fillStyle = '#eee';
    ctx.font = '11px sans-serif';
    ctx.fillText('particles around the estimate', x0 + 6, y0 + 14);
    ctx.fillText('1 px = 1 cm, box 20 cm', x0 + 6, y0 + size - 6);
  }

  function draw() {
    var frame = frames[index];
    var v = view(frame);
    ctx.fillStyle = '#2b2d30';
    ctx.fillRect(0, 0, W, H);
    // Lane lines: edges solid, the lines between lanes dashed.
    header.lanes.forEach(function (line, k) {
      var edge = k === 0 || k === header.lanes.length - 1;
      ctx.strokeStyle = edge ? '#f2d64b' : '#dddddd';
      ctx.lineWidth = edge ? 2 : 1;
      ctx.setLineDash(edge ? [] : [6, 8]);
      polyline(v, line, 0);
    });
    ctx.setLineDash([]);
    if (v.s >= 2) {
      ctx.fillStyle = '#4fc3f7';
      for (var i = 0; i + 1 < header.landmarks.length; i += 2) {
        ctx.fillRect((header.landmarks[i] - v.cx) * v.s + W / 2 - 1.5, H / 2 - (header.landmarks[i + 1] - v.cy) * v.s - 1.5, 3, 3);
      }
    }
    if (!frame) { return; }
    frame.q.forEach(function (q) {
      ctx.strokeStyle = 'rgba(208,76,255,' + (0.15 + 0.85 * q[0]).toFixed(3) + ')';
      ctx.lineWidth = 1 + 2 * q[0];
      polyline(v, q, 1);
    });
    ctx.strokeStyle = '#b6ff3b';
    ctx.lineWidth = 2.5;
    polyline(v, frame.p, 0);
    ctx.lineWidth = 1;
    frame.v.forEach(function (car) {
      box(v, car[1], car[2], car[3], car[4], car[5], '#e8553f');
      if (v.s >= 5) {
        ctx.fillStyle = '#fff';
        ctx.font = '10px sans-serif';
        ctx.fillText(String(car[0]), (car[1] - v.cx) * v.s + W / 2 + 8, H / 2 - (car[2] - v.cy) * v.s - 8);
      }
    });
    box(v, frame.e[0], frame.e[1], frame.e[2], 4.5, 2.0, '#3ddc5a');
    drawInset(frame);
    var state = header.states[frame.b] || '';
    status.textContent = header.scenario + ' seed ' + header.seed + '\nt ' + frame.t.toFixed(1) + ' s  speed ' +
      frame.e[3].toFixed(1) + ' m/s  (limit ' + header.speed_limit_mps.toFixed(1) + ')\n' + state + ', ' +
      frame.v.length + ' vehicles within 150 m';
    clock.textContent = frame.t.toFixed(1) + ' s';
    cursors.forEach(function (c) {
      var x = c.x0 + (c.x1 - c.x0) * Math.max(0, Math.min(1, frame.t / c.t1));
      c.line.setAttribute('x1', x.toFixed(1));
      c.line.setAttribute('x2', x.toFixed(1));
    });
  }

  // True when the canvas shows more than one colour.
  function canvasHasContent() {
    var data = ctx.getImageData(0, 0, W, H).data;
    for (var i = 4; i < data.length; i += 4 * 7) {
      if (data[i] !== data[0] || data[i + 1] !== data[1] || data[i + 2] !== data[2]) { return true; }
    }
    return false;
  }

  function step(wall) {
    if (!playing) { lastWall = null; return; }
    if (lastWall !== null) {
      simTime += (wall - lastWall) / 1000 * Number(rate.value);
      while (index + 1 < frames.length && frames[index + 1].t <= simTime) { index += 1; }
      if (index + 1 >= frames.length) { playing = false; play.textContent = 'Play'; }
      scrub.value = String(index);
      draw();
    }
    lastWall = wall;
    window.requestAnimationFrame(step);
  }

  play.addEventListener('click', function () {
    playing = !playing;
    play.textContent = playing ? 'Pause' : 'Play';
    if (playing) {
      if (index + 1 >= frames.length) { index = 0; }
      simTime = frames.length ? frames[index].t : 0;
      window.requestAnimationFrame(step);
    }
  });
  scrub.addEventListener('input', function () {
    index = Number(scrub.value);
    simTime = frames.length ? frames[index].t : 0;
    draw();
  });
  zoom.addEventListener('change', draw);

  draw();
  body.setAttribute('data-replay-drawn', canvasHasContent() ? 'true' : 'false');
})();
