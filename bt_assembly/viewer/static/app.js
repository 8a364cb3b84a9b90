// bt-assembly viewer: a recorded run, tick by tick (served by bt_assembly/viewer/server.py).
// Every value shown is read from the run log's records; nothing is fetched but /api/run.
"use strict";

const $ = (id) => document.getElementById(id);

// The last [tick, value] of a change list at or before `tick` (the list is in tick order).
function lastAt(changes, tick, initial) {
  let lo = 0, hi = changes.length - 1, found = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (changes[mid][0] <= tick) { found = mid; lo = mid + 1; } else { hi = mid - 1; }
  }
  return found < 0 ? initial : changes[found][1];
}

function text(value) {
  if (typeof value === "string") return value;
  return JSON.stringify(value);
}

class Viewer {
  constructor(run) {
    this.run = run;
    this.ticks = run.ticks;
    this.period = (run.header.tree && run.header.tree.tick_period_s) || 0.05;
    this.skeleton = run.header.skeleton || [];
    this.initialBoard = run.header.blackboard || {};
    this.params = {};
    this.collapsed = new Set();
    this.tick = 0;
    this.timer = null;
    this.index();
  }

  index() {
    this.status = {}; this.feedback = {}; this.board = {}; this.events = [];
    this.force = []; this.tcp = []; this.heavy = [];
    for (const node of this.skeleton) { this.status[node.path] = []; this.feedback[node.path] = []; }
    for (const key of Object.keys(this.initialBoard)) this.board[key] = [];
    const walk = (spec) => {
      if (!spec) return;
      this.params[spec.path] = {type: spec.type, params: spec.params,
                                conditions: spec.conditions, remap: spec.remap};
      for (const group of Object.values(spec.children || {})) group.forEach(walk);
    };
    walk(this.run.header.tree && this.run.header.tree.root);
    this.indexFrom(0);
  }

  // Add the ticks from `start` on to the change lists (a live run's new ticks only).
  indexFrom(start) {
    this.ticks.slice(start).forEach((record, offset) => {
      const i = start + offset;
      for (const [path, status] of Object.entries(record.changed || {})) {
        (this.status[path] = this.status[path] || []).push([i, status]);
      }
      for (const [path, message] of Object.entries(record.feedback || {})) {
        (this.feedback[path] = this.feedback[path] || []).push([i, message]);
      }
      for (const [key, value] of Object.entries(record.blackboard || {})) {
        (this.board[key] = this.board[key] || []).push([i, value]);
      }
      for (const event of record.events || []) {
        this.events.push({tick: i, time_s: record.time_s, kind: event.kind, node: event.node,
                          message: event.message});
      }
      const world = record.world || {}, t = record.time_s + this.period;
      if (typeof world.load_cell_n === "number") this.force.push([t, world.load_cell_n]);
      if (Array.isArray(world.tcp_m) && world.tcp_m.length === 3) this.tcp.push([t, world.tcp_m]);
      if (typeof world.heavy_displacement_m === "number") {
        this.heavy.push([t, world.heavy_displacement_m]);
      }
    });
  }

  statusAt(path, tick) { return lastAt(this.status[path] || [], tick, "INVALID"); }

  runningSeconds(path, tick) {
    let total = 0, since = null;
    for (const [i, status] of this.status[path] || []) {
      if (i > tick) break;
      if (status === "RUNNING" && since === null) since = i;
      if (status !== "RUNNING" && since !== null) { total += i - since; since = null; }
    }
    if (since !== null) total += tick + 1 - since;
    return total * this.period;
  }

  // -- drawing -------------------------------------------------------------------------------

  build() {
    const header = this.run.header;
    $("title").textContent = `${(header.tree && header.tree.name) || "run"} (seed ${header.seed})`;
    $("outcome").textContent = this.run.problem
      ? `broken log: ${this.run.problem}; showing the ${this.ticks.length} ticks before it`
      : this.run.end ? `outcome: ${this.run.end.outcome}`
      : "no end record: the run was cut off; showing the ticks it holds";
    const slider = $("tick");
    slider.max = Math.max(0, this.ticks.length - 1);
    slider.addEventListener("input", () => this.show(Number(slider.value)));
    this.buildTree();
    this.buildMarks();
    this.buildPlot();
    $("play").addEventListener("click", () => this.toggle());
    $("filter").addEventListener("input", () => this.showBoard());
    document.addEventListener("keydown", (event) => {
      if (event.target === $("filter")) return;
      if (event.key === "ArrowRight") { this.show(this.tick + 1); event.preventDefault(); }
      else if (event.key === "ArrowLeft") { this.show(this.tick - 1); event.preventDefault(); }
      else if (event.key === " ") { this.toggle(); event.preventDefault(); }
    });
    this.show(0);
  }

  // The tree as a top-down graph (an SVG): leaves side by side, a parent above the middle of
  // its children, an edge from each parent to each child. A folded node hides its subtree.
  buildTree() {
    const ns = "http://www.w3.org/2000/svg";
    const tree = $("tree");
    tree.textContent = "";
    const paths = this.skeleton.map((n) => n.path);
    const hidden = [...this.collapsed];
    const shown = this.skeleton.filter((n) => !hidden.some((p) => n.path.startsWith(p + "/")));
    const children = {};
    for (const node of shown) {
      const parent = node.path.includes("/") ? node.path.slice(0, node.path.lastIndexOf("/")) : null;
      if (parent !== null) (children[parent] = children[parent] || []).push(node.path);
    }
    const x = {}, depth = {};
    let slot = 0;
    const place = (path) => {
      const kids = this.collapsed.has(path) ? [] : (children[path] || []);
      kids.forEach(place);
      x[path] = kids.length ? (x[kids[0]] + x[kids[kids.length - 1]]) / 2 : slot++;
    };
    for (const node of shown) depth[node.path] = node.depth;
    if (shown.length) place(shown[0].path);
    const W = 100, H = 60, box = [94, 36];
    const svg = document.createElementNS(ns, "svg");
    svg.setAttribute("width", Math.max(1, slot) * W + 10);
    svg.setAttribute("height", (Math.max(0, ...shown.map((n) => n.depth)) + 1) * H + 10);
    svg.id = "tree-graph";
    const at = (path) => [5 + x[path] * W, 5 + depth[path] * H];
    for (const [parent, kids] of Object.entries(children)) {
      if (this.collapsed.has(parent)) continue;
      for (const kid of kids) {
        const [px, py] = at(parent), [cx, cy] = at(kid);
        const edge = document.createElementNS(ns, "path");
        edge.setAttribute("d", `M${px + box[0] / 2},${py + box[1]} C${px + box[0] / 2},${py + H - 8}`
          + ` ${cx + box[0] / 2},${cy - 18} ${cx + box[0] / 2},${cy}`);
        edge.setAttribute("class", "edge");
        svg.append(edge);
      }
    }
    for (const node of shown) {
      const [nx, ny] = at(node.path);
      const group = document.createElementNS(ns, "g");
      group.setAttribute("class", "node");
      group.setAttribute("transform", `translate(${nx},${ny})`);
      group.dataset.path = node.path;
      const title = document.createElementNS(ns, "title");
      title.textContent = `${node.path} (${node.shape})`;
      const rect = document.createElementNS(ns, "rect");
      rect.setAttribute("width", box[0]); rect.setAttribute("height", box[1]); rect.setAttribute("rx", 5);
      rect.setAttribute("class", "status INVALID");
      const name = document.createElementNS(ns, "text");
      name.setAttribute("x", 16); name.setAttribute("y", 15); name.setAttribute("class", "name");
      name.textContent = node.name.length > 13 ? node.name.slice(0, 12) + "…" : node.name;
      const label = document.createElementNS(ns, "text");
      label.setAttribute("x", 16); label.setAttribute("y", 31); label.setAttribute("class", "label");
      const parent = paths.some((p) => p.startsWith(node.path + "/"));
      group.append(title, rect, name, label);
      if (parent) {
        const toggle = document.createElementNS(ns, "text");
        toggle.setAttribute("x", 3); toggle.setAttribute("y", 15); toggle.setAttribute("class", "toggle");
        toggle.textContent = this.collapsed.has(node.path) ? "▸" : "▾";
        toggle.addEventListener("click", (event) => {
          event.stopPropagation();
          if (this.collapsed.has(node.path)) this.collapsed.delete(node.path);
          else this.collapsed.add(node.path);
          this.buildTree();
          this.showTree();
        });
        group.append(toggle);
      }
      group.addEventListener("click", () => { this.selected = node.path; this.showTree(); });
      svg.append(group);
    }
    tree.append(svg);
  }

  buildMarks() {
    const marks = $("marks");
    marks.textContent = "";
    $("events").textContent = "";
    const last = Math.max(1, this.ticks.length - 1);
    const byTick = new Map();
    for (const event of this.events) {
      if (!byTick.has(event.tick)) byTick.set(event.tick, []);
      byTick.get(event.tick).push(event);
    }
    const rank = ["slip", "fault", "detector_fault", "sensor_fault"];
    for (const [tick, events] of byTick) {
      const kinds = [...new Set(events.map((e) => e.kind))];
      const first = rank.find((k) => kinds.includes(k)) || kinds[0];
      const mark = document.createElement("span");
      mark.className = `mark ${first}`;
      mark.style.left = `${(100 * tick) / last}%`;
      mark.title = events.map((e) => `${e.kind} at ${e.time_s.toFixed(2)} s: ${e.message}`)
        .join("\n");
      mark.dataset.tick = tick;
      mark.dataset.kinds = kinds.join(" ");
      mark.addEventListener("click", () => this.show(tick));
      marks.append(mark);
    }
    const list = $("events");
    this.events.forEach((event, i) => {
      const item = document.createElement("li");
      item.dataset.index = i;
      item.textContent = `t=${event.time_s.toFixed(2)} s [${event.kind}] ${event.node}: ${event.message}`;
      item.addEventListener("click", () => this.show(event.tick));
      list.append(item);
    });
  }

  // The paper's Fig. 9 over the run, one panel per quantity the log holds, a shared time
  // axis and one cursor: the load cell's force; the detector's slip probability with its
  // flag, the aggregator's evidence (1: it declares) and the declaration (blackboard keys, as
  // steps); how far the TCP and the heavy object have moved since the start (m).
  buildPlot() {
    const svg = $("plot");
    const ns = "http://www.w3.org/2000/svg";
    svg.textContent = "";
    const end = (this.ticks.length + 1) * this.period;
    this.x = (t) => (600 * t) / end;
    const time = (i) => this.ticks[i].time_s + this.period;
    const steps = (key) => {  // a blackboard key's changes as a step line, numbers and bools
      const points = [];
      for (const [i, value] of this.board[key] || []) {
        if (typeof value !== "number" && typeof value !== "boolean") continue;
        if (points.length) points.push([time(i), points[points.length - 1][1]]);
        points.push([time(i), Number(value)]);
      }
      if (points.length) points.push([end, points[points.length - 1][1]]);
      return points;
    };
    const start = this.tcp.length ? this.tcp[0][1] : [0, 0, 0];
    const travel = this.tcp.map(([t, p]) => [t, Math.hypot(p[0] - start[0], p[1] - start[1],
                                                           p[2] - start[2])]);
    const panels = [
      {name: "force", title: "load cell", unit: "N",
       lines: [["force", this.force, "#1f77b4"]]},
      {name: "slip", title: "slip probability, flag, the aggregator's evidence, declared",
       unit: "", range: [0, 1],
       lines: [["slip_probability", steps("slip_probability"), "#ff7f0e"],
               ["slip_flag", steps("slip_flag"), "#7f7f7f"],
               ["slip_evidence", steps("slip_evidence"), "#8c564b"],
               ["slip_declared", steps("slip_declared"), "#d62728"]]},
      {name: "motion", title: "travel of the TCP, of the heavy object", unit: "m",
       lines: [["tcp", travel, "#2ca02c"], ["heavy", this.heavy, "#9467bd"]]},
    ].filter((panel) => panel.lines.some(([, points]) => points.length));
    const caption = (y, text) => {  // a panel's one line of text, at its top left
      const label = document.createElementNS(ns, "text");
      label.setAttribute("x", "4"); label.setAttribute("y", String(y));
      label.setAttribute("font-size", "12");
      label.textContent = text;
      return label;
    };
    const H = 90;
    svg.setAttribute("viewBox", `0 0 600 ${H * Math.max(1, panels.length)}`);
    svg.style.height = `${H * Math.max(1, panels.length)}px`;
    panels.forEach((panel, index) => {
      const group = document.createElementNS(ns, "g");
      group.setAttribute("class", "panel");
      group.dataset.panel = panel.name;
      let low = panel.range ? panel.range[0] : Infinity;
      let high = panel.range ? panel.range[1] : -Infinity;
      for (const [, points] of panel.lines) {
        for (const [, v] of points) { if (v < low) low = v; if (v > high) high = v; }
      }
      if (!(high > low)) high = low + 1;
      const top = index * H;
      const y = (v) => top + H - 6 - ((H - 24) * (v - low)) / (high - low);
      for (const [name, points, colour] of panel.lines) {
        if (!points.length) continue;
        const line = document.createElementNS(ns, "polyline");
        line.setAttribute("points", points.map(([t, v]) => `${this.x(t)},${y(v)}`).join(" "));
        line.setAttribute("fill", "none");
        line.setAttribute("stroke", colour);
        line.setAttribute("id", name);
        line.dataset.points = points.length;
        group.append(line);
      }
      const unit = panel.unit ? ` ${panel.unit}` : "";
      const label = caption(top + 13, `${panel.title}: ${low.toFixed(2)}-${high.toFixed(2)}${unit}`);
      if (index) {
        const rule = document.createElementNS(ns, "line");
        rule.setAttribute("x1", "0"); rule.setAttribute("x2", "600");
        rule.setAttribute("y1", String(top)); rule.setAttribute("y2", String(top));
        rule.setAttribute("stroke", "#ddd");
        group.append(rule);
      }
      group.append(label);
      svg.append(group);
    });
    if (!panels.length) {
      svg.append(caption(14, "no load-cell or motion telemetry in this log"));
    }
    const cursor = document.createElementNS(ns, "line");
    cursor.setAttribute("id", "cursor");
    cursor.setAttribute("y1", "0"); cursor.setAttribute("y2", String(H * Math.max(1, panels.length)));
    cursor.setAttribute("stroke", "#d62728");
    svg.append(cursor);
  }

  show(tick) {
    this.tick = Math.max(0, Math.min(this.ticks.length - 1, tick));
    $("tick").value = this.tick;
    const record = this.ticks[this.tick] || {time_s: 0};
    $("clock").textContent = `tick ${this.tick}, ${record.time_s.toFixed(2)} s`;
    document.body.dataset.tick = this.tick;
    this.showTree();
    this.showBoard();
    const time = record.time_s + this.period;
    const cursor = $("cursor");
    if (cursor) {
      cursor.setAttribute("x1", this.x(time)); cursor.setAttribute("x2", this.x(time));
      cursor.dataset.time = time.toFixed(3);
    }
    this.showFrames();
    for (const item of $("events").children) {
      item.classList.toggle("current", this.events[item.dataset.index].tick === this.tick);
    }
  }

  // The camera frames recorded at or before the tick (run --frames), where the log has them.
  showFrames() {
    const frames = this.run.frames || [];
    $("cameras").hidden = !frames.length;
    const current = lastAt(frames, this.tick, null);
    for (const camera of ["overview", "wrist"]) {
      const image = $(`frame-${camera}`);
      const name = current && current[camera];
      if (name && image.dataset.name !== name) {
        image.src = `/frames/${name}`;
        image.dataset.name = name;
      }
    }
  }

  showTree() {
    for (const group of $("tree").querySelectorAll(".node")) {
      const path = group.dataset.path;
      const status = this.statusAt(path, this.tick);
      group.dataset.status = status;
      group.querySelector("rect").setAttribute("class", `status ${status}`);
      group.querySelector(".label").textContent = status;
      group.classList.toggle("selected", path === this.selected);
    }
    const details = $("details");
    details.textContent = "";
    if (this.selected) {
      const spec = this.params[this.selected] || {};
      const pre = document.createElement("pre");
      pre.textContent = [
        `${this.selected} (${spec.type || "?"})`,
        `status: ${this.statusAt(this.selected, this.tick)}`,
        `feedback: ${lastAt(this.feedback[this.selected] || [], this.tick, "")}`,
        `RUNNING for ${this.runningSeconds(this.selected, this.tick).toFixed(2)} s so far`,
        `params: ${JSON.stringify(spec.params || {})}`,
        spec.conditions ? `conditions: ${JSON.stringify(spec.conditions)}` : "",
        spec.remap ? `remap: ${JSON.stringify(spec.remap)}` : "",
      ].filter(Boolean).join("\n");
      details.append(pre);
    }
  }

  showBoard() {
    const filter = $("filter").value.trim();
    const body = $("blackboard").querySelector("tbody");
    body.textContent = "";
    for (const key of Object.keys(this.board).sort()) {
      if (filter && !key.includes(filter)) continue;
      const changes = this.board[key];
      const initial = key in this.initialBoard ? this.initialBoard[key] : undefined;
      const value = lastAt(changes, this.tick, initial);
      if (value === undefined) continue;
      const row = document.createElement("tr");
      row.dataset.key = key;
      row.classList.toggle("changed", changes.some(([i]) => i === this.tick));
      const name = document.createElement("td"); name.textContent = key;
      const cell = document.createElement("td"); cell.textContent = text(value);
      row.append(name, cell);
      body.append(row);
    }
  }

  // A live run's new ticks (run --view): index again, redraw, follow the newest tick unless
  // the user moved away from it.
  append(update) {
    const following = this.tick >= this.ticks.length - 1;
    const start = this.ticks.length;
    this.ticks.push(...update.ticks);
    this.run.end = update.end;
    if (!this.skeleton.length && update.header && update.header.skeleton) {
      this.run.header = update.header;  // the page opened before the run started
      this.skeleton = update.header.skeleton;
      this.initialBoard = update.header.blackboard || {};
      this.buildTree();
      this.index();
    } else {
      this.indexFrom(start);
    }
    $("tick").max = Math.max(0, this.ticks.length - 1);
    $("outcome").textContent = update.end ? `outcome: ${update.end.outcome}` : "live: running";
    if (update.end) $("next-tick").hidden = true;
    this.buildMarks();
    this.buildPlot();
    this.show(following ? this.ticks.length - 1 : this.tick);
  }

  poll() {
    fetch(`/api/run?since=${this.ticks.length}`).then((r) => r.json()).then((update) => {
      if (update.ticks.length || update.end) this.append(update);
      if (!update.end) setTimeout(() => this.poll(), 300);
    }).catch(() => setTimeout(() => this.poll(), 1000));
  }

  toggle() {
    if (this.timer !== null) {
      clearInterval(this.timer); this.timer = null; $("play").textContent = "play"; return;
    }
    $("play").textContent = "pause";
    const speed = Number($("speed").value) || 1;
    this.timer = setInterval(() => {
      if (this.tick >= this.ticks.length - 1) { this.toggle(); return; }
      this.show(this.tick + 1);
    }, Math.max(5, (1000 * this.period) / speed));
  }
}

// A campaign's page: its episodes, sortable, each opening its run log where eval --logs wrote one.
function showCampaign(campaign) {
  document.body.dataset.page = "campaign";
  $("timeline").hidden = true;
  document.querySelector("main").hidden = true;
  const summary = campaign.summary || {};
  $("title").textContent = `campaign ${campaign.folder}`;
  $("outcome").textContent = summary.episodes === undefined ? "" :
    `${summary.successes}/${summary.episodes} succeeded, ${summary.false_declarations} false declarations`;
  const columns = [
    ["seed", (e) => e.seed], ["outcome", (e) => e.outcome], ["safety", (e) => e.safety],
    ["failure", (e) => e.failure_reason || ""],
    ["slips", (e) => `${e.slips_detected}/${e.true_slips}`],
    ["false", (e) => e.false_declarations],
    ["latency s", (e) => (e.detection_latency_s || []).join(" ")],
    ["mean grip N", (e) => e.mean_grip_n],
  ];
  const table = document.createElement("table");
  table.id = "campaign";
  const head = table.createTHead().insertRow();
  let order = {column: 0, up: true};
  const body = table.createTBody();
  const fill = () => {
    const key = columns[order.column][1];
    const rows = [...campaign.episodes].sort((a, b) => {
      const x = key(a), y = key(b);
      return (x < y ? -1 : x > y ? 1 : 0) * (order.up ? 1 : -1);
    });
    body.textContent = "";
    for (const episode of rows) {
      const row = body.insertRow();
      row.dataset.seed = episode.seed;
      row.className = episode.success ? "succeeded" : "failed";
      for (const [, value] of columns) row.insertCell().textContent = value(episode);
      const cell = row.insertCell();
      if (episode.has_log) {
        const link = document.createElement("a");
        link.href = `/?episode=${episode.seed}`;
        link.textContent = "open";
        cell.append(link);
      } else {
        cell.textContent = "no log";
      }
    }
  };
  columns.forEach(([name], i) => {
    const cell = document.createElement("th");
    cell.textContent = name;
    cell.addEventListener("click", () => {
      order = {column: i, up: order.column === i ? !order.up : true};
      fill();
    });
    head.append(cell);
  });
  head.append(document.createElement("th"));
  fill();
  document.body.append(table);
  document.body.dataset.ready = "true";
}

const episode = new URLSearchParams(location.search).get("episode");
fetch(episode === null ? "/api/run" : `/api/run?episode=${encodeURIComponent(episode)}`)
  .then((response) => response.json()).then((run) => {
  if (run.campaign) { showCampaign(run.campaign); return; }
  if (run.error) {
    $("outcome").textContent = run.error;
    document.body.dataset.ready = "true";
    return;
  }
  if (episode !== null) {
    const back = document.createElement("a");
    back.href = "/";
    back.textContent = "back to the campaign";
    back.id = "back";
    document.querySelector("header").append(back);
  }
  const viewer = new Viewer(run);
  viewer.build();
  window.viewer = viewer;
  document.body.dataset.ready = "true";
  if (run.live) {
    document.body.dataset.live = "true";
    viewer.show(viewer.ticks.length - 1);  // a live page follows the newest tick
    if (!run.end) { $("outcome").textContent = "live: running"; viewer.poll(); }
    if (run.step_token) {
      const next = $("next-tick");
      next.hidden = false;
      next.addEventListener("click", () => fetch(
        `/api/next?token=${encodeURIComponent(run.step_token)}`, {method: "POST"}));
    }
  }
});
