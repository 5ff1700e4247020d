// bridge_monitor dashboard: renders the snapshot and live events of /ws (read-only; sends nothing).
// The first page lists every bridge of the route (#overview); #bridge=ID shows one bridge's view.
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

function panel(id, name) {
  const p = el("section", "panel bridge");
  p.dataset.bridge = id;
  p.hidden = true;
  const h = el("h2");
  const back = el("a", "back", "all bridges");
  back.href = "#";
  h.append(back, el("span", "bridge-name", name), el("span", "note", name === id ? "" : `id ${id}`),
           el("span", "note", "alarm"), el("span", "alarm-badge"),
           el("span", "note", "last pass"),
           el("span", "pass-badge"), el("span", "sig-badge"));
  const figures = el("div", "figures");
  figures.innerHTML = '<span class="figure">latest MAC <b class="latest-mac">–</b></span>' +
    '<span class="figure f1-figure" hidden>f1 <b class="latest-f1">–</b> Hz</span>' +
    '<span class="figure speed-figure" hidden>speed <b class="latest-speed">–</b> m/s</span>' +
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
  const stored = el("table", "stored");
  stored.innerHTML = "<thead><tr><th>pass</th><th>exit time</th><th>state</th><th>MAC</th><th>f1 [Hz]</th>" +
    "<th>signature</th></tr>" +
    "</thead><tbody></tbody>";
  const older = el("button", "older", "show stored records");
  older.addEventListener("click", () => loadStored(id));
  p.append(h, figures, row, el("h3", "", "Latest mode shapes against the baseline"), shapes,
           el("h3", "", "Refused passes"), refused,
           el("h3", "", "Stored records (newest first, read from the history a page at a time)"), stored, older);
  document.getElementById("bridges").append(p);
  badge(p.querySelector(".alarm-badge"), "none");
  return {el: p, row: overviewRow(id, name), threshold: null, trend: {x: [], mac: [], seq: [], epoch: false},
          chart: null, shapeCharts: []};
}

function overviewRow(id, name) {  // the bridge's line on the first page
  const tr = el("tr");
  tr.dataset.bridge = id;
  const link = el("a", "bridge-link", name);
  link.href = `#bridge=${encodeURIComponent(id)}`;
  const cells = [link, el("span", "row-alarm"), el("span", "row-pass"), el("span", "row-time", "no pass yet"),
                 el("span", "row-mac", "–"), document.createElementNS("http://www.w3.org/2000/svg", "svg")];
  cells[5].setAttribute("class", "spark");
  cells.forEach(c => { const td = el("td"); td.append(c); tr.append(td); });
  document.querySelector("#route-table tbody").append(tr);
  badge(cells[1], "none");
  badge(cells[2], "none");
  return tr;
}

function bridge(id, name) { return bridges[id] || (bridges[id] = panel(id, name || id)); }

const SPARK = {w: 180, h: 36};
function drawSpark(b) {  // a small MAC trend: time along x, the threshold dashed
  const svg = b.row.querySelector(".spark"), t = b.trend;
  svg.setAttribute("viewBox", `0 0 ${SPARK.w} ${SPARK.h}`);
  svg.setAttribute("width", SPARK.w); svg.setAttribute("height", SPARK.h);
  svg.dataset.points = t.x.length;
  if (!t.x.length) { svg.replaceChildren(); return; }
  const ys = b.threshold === null ? t.mac : [...t.mac, b.threshold];
  const x0 = t.x[0], x1 = t.x[t.x.length - 1], lo = Math.min(...ys), hi = Math.max(...ys);
  const px = x => x1 === x0 ? SPARK.w / 2 : 2 + (SPARK.w - 4) * (x - x0) / (x1 - x0);
  const py = y => hi === lo ? SPARK.h / 2 : SPARK.h - 2 - (SPARK.h - 4) * (y - lo) / (hi - lo);
  const pts = t.x.map((x, i) => `${px(x).toFixed(1)},${py(t.mac[i]).toFixed(1)}`).join(" ");
  const ns = "http://www.w3.org/2000/svg";
  const line = document.createElementNS(ns, "polyline");
  line.setAttribute("points", pts); line.setAttribute("class", "spark-mac");
  const parts = [line];
  if (b.threshold !== null) {
    const thr = document.createElementNS(ns, "line");
    const y = py(b.threshold).toFixed(1);
    Object.entries({x1: 0, x2: SPARK.w, y1: y, y2: y, class: "spark-threshold"}).forEach(([k, v]) => thr.setAttribute(k, v));
    parts.push(thr);
  }
  svg.replaceChildren(...parts);
}

function showRow(b, latest) {
  if (!latest) return;
  badge(b.row.querySelector(".row-pass"), latest.state);
  b.row.querySelector(".row-time").textContent = latest.stamp;
  if (latest.valid) b.row.querySelector(".row-mac").textContent = fmt(latest.mac_mean, 4);
}

function showAlarm(b, state) {
  badge(b.el.querySelector(".alarm-badge"), state);
  badge(b.row.querySelector(".row-alarm"), state);
  b.row.dataset.alarm = state;
}

function route() {  // which view the location's #bridge=ID asks for
  const m = /^#bridge=(.*)$/.exec(location.hash);
  const id = m ? decodeURIComponent(m[1]) : null;
  const missing = document.getElementById("no-bridge");
  document.getElementById("overview").hidden = id !== null;
  Object.entries(bridges).forEach(([k, b]) => { b.el.hidden = k !== id; });
  missing.hidden = id === null || id in bridges;
  if (!missing.hidden) {
    missing.textContent = `no bridge with id '${id}' on this route (ids: ${Object.keys(bridges).join(", ") || "none"})`;
  }
  document.body.dataset.view = id === null ? "overview" : id in bridges ? "bridge" : "missing";
}
window.addEventListener("hashchange", route);

function isoTick(seconds) {  // "2026-03-02" at midnight, else "2026-03-02\n08:00" (UTC)
  const t = new Date(seconds * 1e3).toISOString(), hm = t.slice(11, 16);
  return hm === "00:00" ? t.slice(0, 10) : `${t.slice(0, 10)}\n${hm}`;
}

function trendOpts(b) {
  const epoch = b.trend.epoch;
  return {
    width: 760, height: 260, title: "averaged MAC per pass",
    tzDate: ts => uPlot.tzDate(new Date(ts * 1e3), "Etc/UTC"),
    scales: {x: {time: epoch}, y: {range: (u, lo, hi) => {
      const t = b.threshold === null ? lo : b.threshold;
      return [Math.min(lo, t) - 0.005, Math.max(hi, t, 1.0) + 0.001];
    }}},
    series: [{label: epoch ? "exit time (UTC)" : "exit [s]"}, {label: "MAC", stroke: "#1f5fa8", width: 1, points: {show: true, size: 5}},
             {label: "threshold", stroke: "#c62828", dash: [6, 4], width: 1.5, points: {show: false}}],
    axes: [{label: epoch ? "pass exit time (UTC)" : "pass exit, stream time [s] (simulated clock)",
            space: epoch ? 90 : 50,  // px between ticks: room for a date
            values: (u, splits) => {  // dates as ISO text (UTC); kept on the element for tests
              const texts = splits.map(s => epoch ? isoTick(s) : String(s));
              u.root.parentElement.dataset.ticks = texts.join("|");
              return texts;
            }}, {label: "MAC"}],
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
  if (b.chart && b.chartEpoch !== t.epoch) { b.chart.destroy(); b.chart = null; }  // the axis kind changed
  if (!b.chart) { b.chart = new uPlot(trendOpts(b), data, b.el.querySelector(".trend")); b.chartEpoch = t.epoch; }
  else b.chart.setData(data);
  const box = b.el.querySelector(".trend");
  box.dataset.points = t.x.length;
  box.dataset.axis = t.epoch ? "time" : "stream";
  drawSpark(b);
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
  // f1 [Hz] and the convoy's speed [m/s] beside the MAC, where the record carries them (older records do not)
  [[".f1-figure", ".latest-f1", latest.f1_hz, 3], [".speed-figure", ".latest-speed", latest.speed_mps, 2]]
    .forEach(([box, value, v, d]) => {
      q(box).hidden = v === null || v === undefined;
      q(value).textContent = fmt(v, d);
    });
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

async function loadStored(id) {  // the next page of the bridge's stored records, on demand
  const b = bridges[id], button = b.el.querySelector(".older");
  if (b.storedDone) return;
  const url = new URL(`api/records/${encodeURIComponent(id)}`, location.href);
  url.searchParams.set("limit", "50");
  if (b.storedNext) url.searchParams.set("before", b.storedNext);
  if (token) url.searchParams.set("token", token);
  const r = await fetch(url);
  if (!r.ok) { button.textContent = (await r.text()).trim(); button.disabled = true; return; }
  const page = await r.json();
  const body = b.el.querySelector(".stored tbody");
  page.records.forEach(x => {
    const tr = el("tr");
    [x.sequence, x.stamp, x.state, x.valid ? fmt(x.mac_mean, 4) : "–", fmt(x.f1_hz, 3), x.signature]
      .forEach(v => tr.append(el("td", "", String(v))));
    body.append(tr);
  });
  b.storedNext = page.next;
  b.storedDone = page.next === null;
  button.textContent = b.storedDone ? "no older records" : "older records";
  button.disabled = b.storedDone;
  b.el.querySelector(".stored").dataset.rows = body.children.length;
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
  document.getElementById("route-name").textContent = s.route ? `Route ${s.route}` : "Bridges";
  document.getElementById("route-note").textContent = `${s.bridges.length} bridge${s.bridges.length === 1 ? "" : "s"}`;
  for (const v of s.bridges) {
    const b = bridge(v.bridge_id, v.name);
    b.trend = {x: v.trend.x, mac: v.trend.mac, seq: v.trend.sequence, epoch: v.trend.epoch};
    showLatest(b, v.latest, v.threshold);
    showRow(b, v.latest);
    if (v.alarm) showAlarm(b, v.alarm.state);
    b.el.querySelector(".refused tbody").replaceChildren();
    v.refused.forEach(r => addRefused(b, r));
    drawTrend(b);
    drawShapes(b, v.shapes);
    countText(b, v.trend.records, v.trend.decimated);
  }
  onHealth(s.health);
  route();
}

function insertPoint(t, p) {  // in time order: a live pass is the newest, but keep the order whatever comes
  let i = t.x.length;
  while (i > 0 && t.x[i - 1] > p[0]) i--;
  t.x.splice(i, 0, p[0]); t.mac.splice(i, 0, p[1]); t.seq.splice(i, 0, p[2]);
  t.epoch = t.x[0] >= 1e9;  // records.EPOCH_STAMPS_NS in seconds
}

function onRecord(e) {
  const fresh = !(e.bridge_id in bridges);
  const b = bridge(e.bridge_id, e.name);
  showLatest(b, e.latest, e.threshold);
  showRow(b, e.latest);
  if (e.point) {
    insertPoint(b.trend, e.point);
    drawShapes(b, e.shapes);
  }
  if (e.refused) addRefused(b, e.refused);
  drawTrend(b);
  countText(b, e.records, false);
  document.body.dataset.lastRecord = `${e.bridge_id} ${e.latest.sequence}`;  // for tests and the latency bench
  document.body.dataset.lastRecordMs = Date.now();
  if (fresh) route();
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
  alarm: e => Object.entries(e.alarms).forEach(([id, a]) => showAlarm(bridge(id, a.name), a.state)),
  refused: e => { const fresh = !(e.bridge_id in bridges); addRefused(bridge(e.bridge_id, e.name), e.refused); if (fresh) route(); },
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
