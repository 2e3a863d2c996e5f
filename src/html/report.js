// The camp report: draws everything from the embedded data (see src/html/data.rs for its
// layout: angles in 0.1°, σ in 0.01°, series on uniform times). Athlete figures are drawn when
// they scroll into view or before printing, a jump's details when it is opened.
(function () {
  'use strict';
  const started = performance.now();
  const body = document.body;
  body.dataset.errors = '0';
  window.addEventListener('error', function () {
    body.dataset.errors = String(Number(body.dataset.errors) + 1);
  });
  const D = JSON.parse(document.getElementById('camp-data').textContent);
  const root = document.getElementById('report');
  const M = {};
  D.metrics.forEach(function (m, i) { M[m[0]] = i; });
  const S = {};
  D.series.forEach(function (n, i) { S[n] = i; });
  const LABELS = {
    takeoff_to_stable_v: 'take-off to stable V',
    stable_v_duration: 'stable V duration',
    v_angle_stable_mean: 'V-angle, stable mean',
    v_angle_stable_spread: 'V-angle, stable spread',
    v_angle_horizontal_stable_mean: 'horizontal V-angle, stable mean',
    roll_left_stable_mean: 'left roll, stable mean',
    roll_right_stable_mean: 'right roll, stable mean',
    pitch_left_stable_mean: 'left pitch to horizontal, stable mean',
    pitch_right_stable_mean: 'right pitch to horizontal, stable mean',
    opening_asymmetry_max: 'opening asymmetry, largest',
    roll_asymmetry_max: 'roll asymmetry, largest',
    pitch_asymmetry_max: 'pitch asymmetry, largest',
    v_angle_landing: 'V-angle at landing',
    pitch_slope_left_landing: 'left pitch to slope at landing',
    pitch_slope_right_landing: 'right pitch to slope at landing',
    roll_left_landing: 'left roll at landing',
    roll_right_landing: 'right roll at landing',
    landing_slope: 'landing slope (skis on snow)'
  };
  const UNIT = { deg: '°', s: ' s' };
  const PALETTE = ['#1565c0', '#d84315', '#2e7d32', '#6a1b9a', '#00838f', '#ef6c00', '#ad1457',
    '#4e342e', '#283593', '#9e9d24'];

  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c];
    });
  }
  function fmt(v, digits) {
    return v === null || v === undefined || !isFinite(v) ? '–' : v.toFixed(digits);
  }
  function metric(jump, name) { return jump.m[M[name]]; }
  function pm(m, digits) {
    return m ? fmt(m[0], digits) + ' ± ' + fmt(m[1], digits) : '–';
  }
  function recClass(i) {
    if (i === null || i === undefined) return 'none';
    const r = D.recs[i];
    if (r.st === 'failed') return 'bad';
    if (r.st !== 'ok' || r.cons === false) return 'warn';
    return 'ok';
  }
  function recWords(i) {
    if (i === null || i === undefined) return 'no recording';
    const r = D.recs[i];
    let w = r.id + ': ' + r.st.replace('_', ' ');
    if (r.cons === false) w += ', inconsistent noise';
    if (r.err) w += ' (' + r.err + ')';
    return w;
  }

  // Points of series k of a uniform block, scaled.
  function points(u, k, scale) {
    const out = [];
    const v = u.v[k];
    for (let i = 0; i < v.length; i++) {
      out.push([u.t0 + i * u.dt, v[i] === null ? null : v[i] * scale]);
    }
    return out;
  }

  function ticks(lo, hi, n) {
    const span = hi - lo || 1;
    const raw = span / n;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map(function (f) { return f * mag; })
      .find(function (s) { return span / s <= n; }) || raw;
    const out = [];
    for (let t = Math.ceil(lo / step) * step; t <= hi + 1e-9; t += step) out.push(+t.toFixed(10));
    return out;
  }

  // An SVG line chart: lines [{pts: [[x, y|null]], color, label, dash}], bands
  // [{pts: [[x, lo|null, hi]], color}], marks [{x, label}].
  function chart(o) {
    const w = o.w || 900, h = o.h || 230;
    const pad = { l: 50, r: 10, t: 8, b: 34 };
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    function see(x, y) {
      if (y === null || !isFinite(y)) return;
      x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
    }
    o.lines.forEach(function (l) { l.pts.forEach(function (p) { see(p[0], p[1]); }); });
    (o.bands || []).forEach(function (b) {
      b.pts.forEach(function (p) { see(p[0], p[1]); see(p[0], p[2]); });
    });
    if (!isFinite(x0)) return '<p class="muted">No data to draw.</p>';
    if (y1 - y0 < 1) { y0 -= 0.5; y1 += 0.5; }
    const my = 0.05 * (y1 - y0);
    y0 -= my; y1 += my;
    const X = function (x) { return pad.l + (x - x0) / (x1 - x0 || 1) * (w - pad.l - pad.r); };
    const Y = function (y) { return h - pad.b - (y - y0) / (y1 - y0) * (h - pad.t - pad.b); };
    let s = '<svg viewBox="0 0 ' + w + ' ' + h + '" xmlns="http://www.w3.org/2000/svg" role="img"' +
      (o.title ? ' aria-label="' + esc(o.title) + '"' : '') + '>';
    ticks(y0, y1, 5).forEach(function (t) {
      s += '<line x1="' + pad.l + '" x2="' + (w - pad.r) + '" y1="' + Y(t).toFixed(1) + '" y2="' +
        Y(t).toFixed(1) + '" stroke="#eee"/><text x="' + (pad.l - 4) + '" y="' + (Y(t) + 4).toFixed(1) +
        '" font-size="11" text-anchor="end" fill="#555">' + t + '</text>';
    });
    ticks(x0, x1, 10).forEach(function (t) {
      s += '<line y1="' + pad.t + '" y2="' + (h - pad.b) + '" x1="' + X(t).toFixed(1) + '" x2="' +
        X(t).toFixed(1) + '" stroke="#f3f3f3"/><text x="' + X(t).toFixed(1) + '" y="' + (h - pad.b + 14) +
        '" font-size="11" text-anchor="middle" fill="#555">' + t + '</text>';
    });
    s += '<rect x="' + pad.l + '" y="' + pad.t + '" width="' + (w - pad.l - pad.r) + '" height="' +
      (h - pad.t - pad.b) + '" fill="none" stroke="#999"/>';
    s += '<text x="' + ((pad.l + w - pad.r) / 2) + '" y="' + (h - 4) +
      '" font-size="12" text-anchor="middle" fill="#333">' + esc(o.xlab || '') + '</text>';
    s += '<text transform="translate(13,' + ((pad.t + h - pad.b) / 2) + ') rotate(-90)" font-size="12"' +
      ' text-anchor="middle" fill="#333">' + esc(o.ylab || '') + '</text>';
    (o.bands || []).forEach(function (b) {
      let run = [];
      const flush = function () {
        if (run.length > 1) {
          const up = run.map(function (p) { return X(p[0]).toFixed(1) + ',' + Y(p[2]).toFixed(1); });
          const down = run.slice().reverse()
            .map(function (p) { return X(p[0]).toFixed(1) + ',' + Y(p[1]).toFixed(1); });
          s += '<polygon points="' + up.concat(down).join(' ') + '" fill="' + b.color +
            '" fill-opacity="' + (b.opacity || 0.15) + '" stroke="none"/>';
        }
        run = [];
      };
      b.pts.forEach(function (p) { if (p[1] === null) flush(); else run.push(p); });
      flush();
    });
    (o.marks || []).forEach(function (m) {
      if (m.x < x0 || m.x > x1) return;
      s += '<line x1="' + X(m.x).toFixed(1) + '" x2="' + X(m.x).toFixed(1) + '" y1="' + pad.t +
        '" y2="' + (h - pad.b) + '" stroke="#888" stroke-dasharray="3,3"/><text x="' +
        (X(m.x) + 3).toFixed(1) + '" y="' + (pad.t + 11) + '" font-size="10" fill="#666">' +
        esc(m.label) + '</text>';
    });
    o.lines.forEach(function (l) {
      let d = '', pen = false;
      l.pts.forEach(function (p) {
        if (p[1] === null || !isFinite(p[1])) { pen = false; return; }
        d += (pen ? 'L' : 'M') + X(p[0]).toFixed(1) + ' ' + Y(p[1]).toFixed(1);
        pen = true;
      });
      s += '<path d="' + d + '" fill="none" stroke="' + l.color + '" stroke-width="' + (l.width || 1.4) +
        '"' + (l.dash ? ' stroke-dasharray="' + l.dash + '"' : '') + '/>';
    });
    let lx = pad.l + 8;
    o.lines.forEach(function (l) {
      if (!l.label || o.legend === false) return;
      s += '<line x1="' + lx + '" x2="' + (lx + 16) + '" y1="' + (pad.t + 12) + '" y2="' + (pad.t + 12) +
        '" stroke="' + l.color + '" stroke-width="2"' + (l.dash ? ' stroke-dasharray="' + l.dash + '"' : '') +
        '/><text x="' + (lx + 20) + '" y="' + (pad.t + 16) + '" font-size="11" fill="#333">' + esc(l.label) +
        '</text>';
      lx += 30 + 6.5 * l.label.length;
    });
    return s + '</svg>';
  }

  function header() {
    const recs = D.recs;
    const count = function (list, f) { return list.filter(f).length; };
    const jumps = D.jumps;
    let s = '<h1>Camp report: ' + esc(D.title) + '</h1>';
    s += '<div class="counts"><span><b>' + D.athletes.length + '</b> athletes</span><span><b>' +
      jumps.length + '</b> jumps (' + count(jumps, function (j) { return j.st === 'paired'; }) +
      ' paired, ' + count(jumps, function (j) { return j.st === 'single'; }) + ' single, ' +
      count(jumps, function (j) { return j.st === 'failed'; }) + ' failed)</span><span><b>' +
      recs.length + '</b> estimates (' + count(recs, function (r) { return r.st === 'ok'; }) + ' ok, ' +
      count(recs, function (r) { return r.st === 'not_converged'; }) + ' not converged, ' +
      count(recs, function (r) { return r.st === 'failed'; }) + ' failed; ' +
      count(recs, function (r) { return r.cons === false; }) + ' with inconsistent noise)</span></div>';
    s += '<div class="legend"><span><i class="s-ok"></i>estimate ok, noise consistent</span>' +
      '<span><i class="s-warn"></i>not converged or noise inconsistent</span>' +
      '<span><i class="s-bad"></i>failed</span><span><i class="s-none"></i>no recording</span>' +
      '<span>top bar: left | right ski; number: mean V-angle of the stable V, degrees</span></div>';
    return s;
  }

  function failures() {
    const failed = D.recs.filter(function (r) { return r.st === 'failed'; });
    if (!failed.length) return '<p class="muted">No estimate failed.</p>';
    return '<section id="failures"><h2>Failures (' + failed.length + ')</h2><ul>' +
      failed.map(function (r) {
        return '<li><b>' + esc(r.id) + '</b>: ' + esc(r.err || 'no reason given') + '</li>';
      }).join('') + '</ul></section>';
  }

  function labels() {
    const seen = [];
    D.jumps.forEach(function (j) { if (seen.indexOf(j.j) < 0) seen.push(j.j); });
    return seen.sort();
  }

  function health(a) {
    const recs = [];
    D.jumps.forEach(function (j) {
      if (j.a !== a) return;
      [j.l, j.r].forEach(function (i) { if (i !== null && i !== undefined) recs.push(D.recs[i]); });
    });
    const ok = recs.filter(function (r) { return r.st === 'ok'; }).length;
    const cons = recs.filter(function (r) { return r.cons === true; }).length;
    const worst = function (k) {
      let w = null;
      recs.forEach(function (r) { if (r.sig[k] !== null) w = w === null ? r.sig[k] : Math.max(w, r.sig[k]); });
      return w;
    };
    return ok + '/' + recs.length + ' converged, ' + cons + ' consistent; σ ≤ ' +
      fmt(worst(1), 2) + '° pitch0, ' + fmt(worst(3), 2) + ' % gyro bias, ' + fmt(worst(4), 1) +
      ' % magnetometer';
  }

  function overview() {
    const cols = labels();
    const at = {};
    D.jumps.forEach(function (j) { at[j.a + '|' + j.j] = j; });
    let s = '<h2>The camp at a glance</h2><table class="grid"><thead><tr><th></th>' +
      cols.map(function (c) { return '<th>' + esc(c) + '</th>'; }).join('') +
      '<th>calibration health</th></tr></thead><tbody>';
    D.athletes.forEach(function (name, a) {
      s += '<tr><th class="athlete"><a href="#athlete-' + a + '">' + esc(name) + '</a></th>';
      cols.forEach(function (c) {
        const j = at[a + '|' + c];
        if (!j) { s += '<td></td>'; return; }
        const v = metric(j, 'v_angle_stable_mean');
        const tip = name + ', ' + j.j + ': ' + j.st + '; V ' + pm(v, 1) + '°\n' + recWords(j.l) + '\n' +
          recWords(j.r) + (j.n.length ? '\n' + j.n.join('\n') : '');
        s += '<td><button class="cell ' + j.st + '" data-jump="' + esc(j.f) + '" title="' + esc(tip) +
          '"><span class="ski l s-' + recClass(j.l) + '"></span><span class="ski r s-' + recClass(j.r) +
          '"></span><b>' + (v ? v[0].toFixed(0) : '·') + '</b></button></td>';
      });
      s += '<td class="health">' + esc(health(a)) + '</td></tr>';
    });
    return s + '</tbody></table>';
  }

  const METRIC_COLUMNS = ['takeoff_to_stable_v', 'v_angle_stable_mean', 'v_angle_stable_spread',
    'v_angle_horizontal_stable_mean', 'opening_asymmetry_max', 'roll_asymmetry_max', 'v_angle_landing',
    'pitch_slope_left_landing', 'pitch_slope_right_landing'];

  function athleteSection(name, a) {
    const jumps = D.jumps.filter(function (j) { return j.a === a; });
    let s = '<section class="athlete-section" id="athlete-' + a + '"><h2>' + esc(name) + '</h2>' +
      '<div class="plot" data-athlete="' + a + '"><p class="muted">V-angle curves: drawn when shown.</p></div>' +
      '<table class="jumps-table"><thead><tr><th>jump</th><th>status</th><th>clock offset</th>' +
      METRIC_COLUMNS.map(function (m) { return '<th>' + esc(LABELS[m]) + '</th>'; }).join('') +
      '</tr></thead><tbody>';
    jumps.forEach(function (j) {
      s += '<tr><td><a href="#jump-' + esc(j.f) + '" data-open="' + esc(j.f) + '">' + esc(j.j) + '</a></td><td>' +
        esc(j.st) + '</td><td>' + (j.o ? fmt(j.o[0], 3) + ' s' : '–') + '</td>' +
        METRIC_COLUMNS.map(function (m) {
          return '<td>' + pm(metric(j, m), m === 'takeoff_to_stable_v' ? 2 : 1) + '</td>';
        }).join('') + '</tr>';
    });
    s += '</tbody></table>';
    jumps.forEach(function (j) {
      s += '<details class="jump" id="jump-' + esc(j.f) + '" data-jump="' + esc(j.f) + '"><summary>' +
        esc(name + ', ' + j.j) + ' — ' + esc(j.st) + (j.n.length ? ' — ' + j.n.length + ' note' +
        (j.n.length > 1 ? 's' : '') : '') + '</summary><div class="detail"></div></details>';
    });
    return s + '</section>';
  }

  function drawAthlete(el) {
    if (el.dataset.drawn) return;
    el.dataset.drawn = '1';
    const a = Number(el.dataset.athlete);
    const lines = [], bands = [];
    D.jumps.filter(function (j) { return j.a === a && j.ts; }).forEach(function (j, n) {
      const color = PALETTE[n % PALETTE.length];
      const v = points(j.ts, S.v_angle, 0.1);
      const sd = j.ts.v[D.series.length];
      lines.push({ pts: v, color: color, label: j.j, width: 1.2 });
      bands.push({
        color: color, opacity: 0.12,
        pts: v.map(function (p, i) {
          return p[1] === null || sd[i] === null ? [p[0], null, null] : [p[0], p[1] - sd[i] / 100, p[1] + sd[i] / 100];
        })
      });
    });
    el.innerHTML = lines.length ? chart({
      h: 260, lines: lines, bands: bands, xlab: 'time since take-off, s', ylab: 'V-angle, °',
      marks: [{ x: 0, label: 'take-off' }], title: 'V-angle of every jump with its ±1σ band'
    }) : '<p class="muted">No jump of this athlete has V-angle series.</p>';
  }

  function recordingFigure(i, takeoff) {
    if (i === null || i === undefined) return '<p class="muted">No recording.</p>';
    const r = D.recs[i];
    if (!r.att) return '<p class="bad">' + esc(recWords(i)) + '</p>';
    const names = ['roll', 'pitch', 'yaw'], colors = ['#1565c0', '#2e7d32', '#d84315'];
    const lines = [], bands = [];
    names.forEach(function (n, k) {
      const pts = points(r.att, k, 0.1);
      lines.push({ pts: pts, color: colors[k], label: n });
      bands.push({
        color: colors[k], opacity: 0.25,
        pts: pts.map(function (p) {
          const q = Math.min(r.std.v[k].length - 1, Math.max(0, Math.round((p[0] - r.std.t0) / r.std.dt)));
          const s = r.std.v[k][q];
          return p[1] === null || s === null ? [p[0], null, null] : [p[0], p[1] - s / 100, p[1] + s / 100];
        })
      });
    });
    return chart({
      w: 560, h: 220, lines: lines, bands: bands, xlab: 'time on the ski\'s clock, s', ylab: 'angle, °',
      marks: takeoff === null ? [] : [{ x: takeoff, label: 'take-off' }]
    }) + '<p class="muted">' + esc(recWords(i)) + ' — <a href="' + encodeURI(r.id) +
      '/report.svg">the full report.svg</a></p>';
  }

  function drawJump(el) {
    if (el.dataset.drawn) return;
    el.dataset.drawn = '1';
    const j = D.jumps.find(function (x) { return x.f === el.dataset.jump; });
    let s = '';
    if (j.n.length) s += '<ul class="notes">' + j.n.map(function (n) { return '<li>' + esc(n) + '</li>'; }).join('') + '</ul>';
    s += '<table class="metrics"><thead><tr><th>metric</th><th>value ± σ</th></tr></thead><tbody>' +
      D.metrics.map(function (m, k) {
        return '<tr><td>' + esc(LABELS[m[0]] || m[0]) + '</td><td>' + pm(j.m[k], m[1] === 's' ? 3 : 2) +
          (j.m[k] ? UNIT[m[1]] : '') + '</td></tr>';
      }).join('') + '</tbody></table>';
    if (j.o) s += '<p class="muted">Clock offset of the right ski: ' + fmt(j.o[0], 4) + ' ± ' + fmt(1000 * j.o[1], 1) + ' ms; flight ' + fmt(j.fl, 2) + ' s.</p>';
    if (j.ts) {
      const u = j.ts;
      const band = points(u, S.v_angle, 0.1).map(function (p, i) {
        const sd = u.v[D.series.length][i];
        return p[1] === null || sd === null ? [p[0], null, null] : [p[0], p[1] - sd / 100, p[1] + sd / 100];
      });
      const line = function (name, color, label, dash) {
        return { pts: points(u, S[name], 0.1), color: color, label: label, dash: dash };
      };
      const x = 'time since take-off, s';
      const marks = [{ x: 0, label: 'take-off' }, { x: j.fl, label: 'landing' }];
      s += '<div class="figs">' +
        '<figure>' + chart({ w: 560, h: 220, xlab: x, ylab: 'V-angle, °', marks: marks, bands: [{ pts: band, color: '#1565c0' }],
          lines: [line('v_angle', '#1565c0', 'V-angle ±1σ'), line('v_angle_horizontal', '#6a1b9a', 'horizontal', '5,3')] }) +
        '<figcaption>V-angle and its projection on the horizontal plane</figcaption></figure>' +
        '<figure>' + chart({ w: 560, h: 220, xlab: x, ylab: 'roll, outward °', marks: marks,
          lines: [line('roll_left', 'var(--left)', 'left'), line('roll_right', 'var(--right)', 'right')] }) +
        '<figcaption>Roll of each ski, outer edge down positive</figcaption></figure>' +
        '<figure>' + chart({ w: 560, h: 220, xlab: x, ylab: 'pitch, °', marks: marks,
          lines: [line('pitch_left', 'var(--left)', 'left, to horizontal'), line('pitch_right', 'var(--right)', 'right, to horizontal'),
            line('pitch_slope_left', 'var(--left)', 'left, to slope', '4,3'), line('pitch_slope_right', 'var(--right)', 'right, to slope', '4,3')] }) +
        '<figcaption>Pitch of each ski to the horizontal and to the landing slope</figcaption></figure>' +
        '<figure>' + chart({ w: 560, h: 220, xlab: x, ylab: 'right − left, °', marks: marks,
          lines: [line('opening_asymmetry', '#00838f', 'opening'), line('roll_asymmetry', '#ad1457', 'roll', '5,3')] }) +
        '<figcaption>Asymmetry: the right ski\'s opening and roll minus the left\'s</figcaption></figure>' +
        '</div>';
    }
    const to = j.to === null || j.to === undefined ? null : j.to;
    s += '<h3>Attitude of each ski over its recording (the paper\'s Figure 2a, ±1σ)</h3><div class="figs">' +
      '<figure>' + recordingFigure(j.l, to) + '<figcaption>left ski</figcaption></figure>' +
      '<figure>' + recordingFigure(j.r, to === null ? null : to + (j.o ? j.o[0] : 0)) + '<figcaption>right ski</figcaption></figure></div>';
    el.querySelector('.detail').innerHTML = s;
  }

  function recordingsTable() {
    const where = {};
    D.jumps.forEach(function (j) {
      if (j.l !== null && j.l !== undefined) where[j.l] = [D.athletes[j.a], j.j, 'left'];
      if (j.r !== null && j.r !== undefined) where[j.r] = [D.athletes[j.a], j.j, 'right'];
    });
    return '<table class="recs"><thead><tr><th>estimate</th><th>athlete</th><th>jump</th><th>ski</th>' +
      '<th>status</th><th>iterations</th><th>noise consistent</th><th>σ roll0 °</th><th>σ pitch0 °</th>' +
      '<th>σ yaw0 °</th><th>gyro bias σ ≤ %</th><th>magnetometer σ ≤ %</th></tr></thead><tbody>' +
      D.recs.map(function (r, i) {
        const w = where[i] || ['', '', ''];
        const cls = r.st === 'failed' ? ' class="bad"' : r.st !== 'ok' || r.cons === false ? ' class="warn"' : '';
        return '<tr' + cls + '><td>' + esc(r.id) + '</td><td>' + esc(w[0]) + '</td><td>' + esc(w[1]) + '</td><td>' +
          w[2] + '</td><td>' + esc(r.st) + '</td><td>' + (r.it === null ? '–' : r.it) + '</td><td>' +
          (r.cons === null ? '–' : r.cons ? 'yes' : 'no') + '</td><td>' + fmt(r.sig[0], 2) + '</td><td>' +
          fmt(r.sig[1], 2) + '</td><td>' + fmt(r.sig[2], 2) + '</td><td>' + fmt(r.sig[3], 2) + '</td><td>' +
          fmt(r.sig[4], 1) + '</td></tr>';
      }).join('') + '</tbody></table>';
  }

  let html = header() + failures() + overview();
  html += '<details id="recordings"><summary><b>Calibration of every estimate</b> (' + D.recs.length +
    ')</summary><div class="detail"></div></details>';
  D.athletes.forEach(function (name, a) { html += athleteSection(name, a); });
  html += '<p class="muted">Metrics and their σ are defined in telemark\'s README ("Jump analysis"); ' +
    'the σ are first-order bounds from the estimates\' achievable σ. The angle of attack and the ' +
    'body-to-ski angle need the flight path and the body, which ski sensors do not measure.</p>';
  root.innerHTML = html;

  const recordings = document.getElementById('recordings');
  recordings.addEventListener('toggle', function () {
    const el = recordings.querySelector('.detail');
    if (recordings.open && !el.dataset.drawn) { el.dataset.drawn = '1'; el.innerHTML = recordingsTable(); }
  });
  document.querySelectorAll('details.jump').forEach(function (d) {
    d.addEventListener('toggle', function () { if (d.open) drawJump(d); });
  });
  function openJump(folder) {
    const d = document.getElementById('jump-' + folder);
    if (!d) return;
    d.open = true;
    drawJump(d);
    d.scrollIntoView({ block: 'start' });
  }
  root.addEventListener('click', function (e) {
    const target = e.target.closest('[data-jump].cell, a[data-open]');
    if (!target) return;
    e.preventDefault();
    openJump(target.dataset.jump || target.dataset.open);
  });
  const plots = document.querySelectorAll('.plot[data-athlete]');
  if ('IntersectionObserver' in window) {
    const seen = new IntersectionObserver(function (entries) {
      entries.forEach(function (en) {
        if (en.isIntersecting) { drawAthlete(en.target); seen.unobserve(en.target); }
      });
    }, { rootMargin: '300px' });
    plots.forEach(function (p) { seen.observe(p); });
  } else {
    plots.forEach(drawAthlete);
  }
  window.addEventListener('beforeprint', function () { plots.forEach(drawAthlete); });
  if (location.hash.indexOf('#jump-') === 0) openJump(location.hash.slice(6));
  body.dataset.renderMs = (performance.now() - started).toFixed(0);
  body.dataset.ready = '1';
})();
