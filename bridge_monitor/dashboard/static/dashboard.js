// bridge_monitor dashboard: renders the snapshot and live events of /ws (read-only; sends nothing).
"use strict";
const params = new URLSearchParams(location.search);
const token = params.get("token");
const bridges = {};  // bridge id -> {el, trend: {x, mac, seq}, charts}
const STATES = ["consistent", "deviates", "undetermined", "invalid", "none"];

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

function badge(e, state) {  // keeps the element's first class (its role: alarm-badge, pass-badge)
  const s = STATES.includes(state) ? state : "none";
  e.dataset.role = e.dataset.role || e.className.split(" ")[0];
  e.className = `${e.dataset.role} badge badge-${s}`;
  e.textContent = state || "none";
  e.dataset.state = state || "none";
}

function fmt(v, d) { return v === null || v === undefined ? "–" : Number(v).toFixed(d); }

function panel(id) {
  const p = el("section", "panel bridge");
  p.dataset.bridge = id;
  const h = el("h2");
  h.append(el("span", "", "bridge " + id), el("span", "note", "alarm"), el("span", "alarm-badge"),
           el("span", "note", "last pass"),
           el("span", "pass-badge"), el("span", "sig-badge"));
  const figures = el("div", "figures");
  figures.innerHTML = '<span class="figure">latest MAC <b class="latest-mac">–</b></span>' +
    '<span class="figure">threshold <b class="threshold">–</b></span>' +
    '<span class="figure">pass <b class="latest-seq">–</b></span>' +
    '<span class="note trend-count"></span>';
  const modes = el("table", "modes");
  const row = el("div", "row");
  const trend = el("div", "trend");
  row.append(trend, modes);
  const shapes = el("div", "shapes");
  const refused = el("table", "refused");
  refused.innerHTML = "<thead><tr><th>pass</th><th>by</th><th>when</th><th>why refused</th></tr></thead><tbody></tbody>";
  p.append(h, figures, row, el("h3", "", "Latest mode shapes against the baseline"), shapes,
           el("h3", "", "Refused passes"), refused);
  document.getElementById("bridges").append(p);
  badge(p.querySelector(".alarm-badge"), "none");
  return {el: p, threshold: null, trend: {x: [], mac: [], seq: []}, chart: null, shapeCharts: []};
}

function bridge(id) { return bridges[id] || (bridges[id] = panel(id)); }

function trendOpts(b) {
  return {
    width: 760, height: 260, title: "averaged MAC per pass",
    scales: {x: {time: false}, y: {range: (u, lo, hi) => {
      const t = b.threshold === null ? lo : b.threshold;
      return [Math.min(lo, t) - 0.005, Math.max(hi, t, 1.0) + 0.001];
    }}},
    series: [{label: "record"}, {label: "MAC", stroke: "#1f5fa8", width: 1, points: {show: true, size: 5}},
             {label: "threshold", stroke: "#c62828", dash: [6, 4], width: 1.5, points: {show: false}}],
    axes: [{label: "record number (history)", incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000]},
           {label: "MAC"}],
    hooks: {drawClear: [u => {  // the alarm band: everything below the threshold
      if (b.threshold === null) return;
      const y = u.valToPos(b.threshold, "y", true), {left, top, width, height} = u.bbox;
      u.ctx.fillStyle = "rgba(198, 40, 40, 0.08)";
      u.ctx.fillRect(left, y, width, top + height - y);
    }]},
  };
}

function drawTrend(b) {
  const t = b.trend, thr = t.x.map(() => b.threshold);
  const data = [t.x, t.mac, thr];
  if (!b.chart) b.chart = new uPlot(trendOpts(b), data, b.el.querySelector(".trend"));
  else b.chart.setData(data);
  b.el.querySelector(".trend").dataset.points = t.x.length;
}

function shapeChart(m, target) {
  const xs = [...new Set([...m.x, ...(m.baseline_x || [])])].sort((a, c) => a - c);
  const pick = (px, py) => xs.map(x => { const i = px.indexOf(x); return i < 0 ? null : py[i]; });
  const est = pick(m.x, m.estimate);
  const base = m.baseline ? pick(m.baseline_x, m.baseline) : xs.map(() => null);
  const supports = xs.map((x, i) => (i === 0 || i === xs.length - 1) ? 0 : null);
  return new uPlot({
    width: 340, height: 220, title: `mode ${m.mode}: MAC ${fmt(m.mac, 4)}`,
    scales: {x: {time: false}, y: {range: [-1.15, 1.15]}},
    series: [{label: "x [m]"},
             {label: "baseline", stroke: "#555", width: 1.5, spanGaps: true, points: {show: false}},
             {label: "estimate", stroke: "#1f5fa8", width: 1.5, spanGaps: true, points: {show: true, size: 6}},
             {label: "support (known zero)", stroke: "#000", width: 0, paths: () => null,
              points: {show: true, size: 11, fill: "#000"}}],
    axes: [{label: "x along the bridge [m]"}, {}],
  }, [xs, base, est, supports], target);
}

function drawShapes(b, shapes) {
  const box = b.el.querySelector(".shapes");
  b.shapeCharts.forEach(c => c.destroy());
  box.replaceChildren();
  b.shapeCharts = shapes ? shapes.modes.map(m => shapeChart(m, box)) : [];
}

function showLatest(b, latest, threshold) {
  if (!latest) return;
  b.threshold = threshold;
  const q = s => b.el.querySelector(s);
  if (latest.valid) q(".latest-mac").textContent = fmt(latest.mac_mean, 4);
  q(".threshold").textContent = fmt(threshold, 4);
  q(".latest-seq").textContent = latest.sequence;
  badge(q(".pass-badge"), latest.state);
  const sig = q(".sig-badge");
  sig.textContent = latest.signature || "";
  sig.className = `sig-badge badge sig-${latest.signature_status || "unsigned"}`;
  if (latest.valid) {
    const modes = q(".modes");
    modes.innerHTML = "<tr><th>mode</th><th>MAC</th></tr>" +
      latest.mac.map((v, k) => `<tr><td>${k + 1}</td><td class="mode-mac">${fmt(v, 4)}</td></tr>`).join("");
  }
}

function addRefused(b, r) {
  const tr = el("tr");
  [r.sequence, r.source, r.stamp, r.reason].forEach(v => tr.append(el("td", "", String(v))));
  b.el.querySelector(".refused tbody").prepend(tr);
}

function countText(b, records, decimated) {
  const n = b.trend.x.length;
  b.el.querySelector(".trend-count").textContent =
    `${records} records, ${n} points in the trend` + (decimated ? " (decimated: min and max per bucket)" : "");
}

function onSnapshot(s) {
  for (const v of s.bridges) {
    const b = bridge(v.bridge_id);
    b.trend = {x: v.trend.x, mac: v.trend.mac, seq: v.trend.sequence};
    showLatest(b, v.latest, v.threshold);
    if (v.alarm) badge(b.el.querySelector(".alarm-badge"), v.alarm.state);
    b.el.querySelector(".refused tbody").replaceChildren();
    v.refused.forEach(r => addRefused(b, r));
    drawTrend(b);
    drawShapes(b, v.shapes);
    countText(b, v.trend.records, v.trend.decimated);
  }
  onHealth(s.health);
}

function onRecord(e) {
  const b = bridge(e.bridge_id);
  showLatest(b, e.latest, e.threshold);
  if (e.point) {
    b.trend.x.push(e.point[0]); b.trend.mac.push(e.point[1]); b.trend.seq.push(e.point[2]);
    drawShapes(b, e.shapes);
  }
  if (e.refused) addRefused(b, e.refused);
  drawTrend(b);
  countText(b, e.records, false);
  document.body.dataset.lastRecord = `${e.bridge_id} ${e.latest.sequence}`;  // for tests and the latency bench
  document.body.dataset.lastRecordMs = Date.now();
}

function onHealth(h) {
  document.getElementById("stale-note").textContent = `stale: silent for more than ${h.stale_after_s} s`;
  const body = document.querySelector("#health tbody");
  body.replaceChildren(...h.nodes.map(n => {
    const tr = el("tr", (n.stale ? "stale " : "") + "level-" + n.level);
    tr.dataset.node = n.name;
    tr.dataset.stale = n.stale;
    [n.name, n.stale ? "STALE" : ["OK", "WARN", "ERROR", "STALE"][n.level] || n.level,
     `${n.age_s} s ago`, n.message].forEach(v => tr.append(el("td", "", String(v))));
    return tr;
  }));
}

const handlers = {
  snapshot: onSnapshot, record: onRecord, health: onHealth,
  alarm: e => Object.entries(e.alarms).forEach(([id, a]) => badge(bridge(id).el.querySelector(".alarm-badge"), a.state)),
  refused: e => addRefused(bridge(e.bridge_id), e.refused),
};

function connect() {
  const url = new URL("ws", location.href);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  if (token) url.searchParams.set("token", token);
  const ws = new WebSocket(url);
  const conn = document.getElementById("connection");
  ws.onopen = () => { conn.textContent = "live"; conn.className = "badge badge-consistent"; };
  ws.onmessage = m => {
    const e = JSON.parse(m.data);
    (handlers[e.type] || (() => {}))(e);
    if (e.type === "snapshot") document.body.dataset.ready = "1";
    document.body.dataset.events = (Number(document.body.dataset.events || 0) + 1);
  };
  ws.onclose = () => {
    conn.textContent = "disconnected, retrying"; conn.className = "badge badge-deviates";
    setTimeout(connect, 2000);
  };
}
connect();
