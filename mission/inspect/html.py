"""One self-contained HTML page for a flight: the map, the report, and a timeline slider that
shows the tree (statuses, messages) and the blackboard at every tick.

Nothing is fetched: the map is an inline base64 PNG, the script and style are inline. The page
carries only the changes (a node's status or message, the set of nodes a tick visited, the
blackboard keys that changed), and its script rebuilds any tick from them, so the page grows
with what happened, not with the number of ticks times the size of the tree.

Opening ``page.html#t=SECONDS`` starts the slider at that time.
"""
from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import matplotlib.pyplot as plt
import py_trees.console
import py_trees.display

from mission.inspect.history import STATUSES
from mission.inspect.logdir import FlightLog
from mission.inspect.plot import DPI, draw_map
from mission.inspect.report import report

_STATUS_SYMBOLS = {"SUCCESS": py_trees.console.check_mark, "FAILURE": py_trees.console.multiplication_x,
                   "RUNNING": "*", "INVALID": "-"}
_TYPES = ("sequence_with_memory", "sequence_without_memory", "selector_with_memory", "selector_without_memory",
          "parallel", "decorator", "behaviour")


def page_data(log: FlightLog) -> dict:
    """What the page's script needs, as plain JSON: the tree's shape and every change."""
    history = log.history
    t0_s = history.times_s[0]
    messages: dict[str, int] = {}
    changes: list[int] = []
    for change in history.changes:
        changes += [change.index, change.node, STATUSES.index(change.status),
                    messages.setdefault(change.message, len(messages))]
    return {
        "mission": log.name,
        "nodes": [[node.name, node.type, node.parent] for node in history.nodes],
        "root": history.root,
        "times": [round(time_s - t0_s, 2) for time_s in history.times_s],
        "t0": t0_s,
        "statuses": list(STATUSES),
        "status_symbols": _STATUS_SYMBOLS,
        "type_symbols": {kind: py_trees.display.unicode_symbols[kind] for kind in _TYPES},
        "messages": list(messages),
        "changes": changes,                                     # flat: index, node, status, message
        "ticked": [[index, sorted(ids)] for index, ids in history.ticked],
        "board": [[index, changed] for index, changed in history.board],
    }


def map_png(log: FlightLog) -> tuple[bytes, dict]:
    """The map as PNG bytes, and how (east, north) metres map to its pixels (y down)."""
    fig, ax = draw_map(log)
    try:
        fig.canvas.draw()
        width_px, height_px = fig.canvas.get_width_height()
        (x0, y0), (x1, y1) = ax.transData.transform([(0.0, 0.0), (1.0, 1.0)])
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=DPI)
    finally:
        plt.close(fig)
    # display coordinates have y up from the bottom; image rows go down from the top
    transform = {"width": width_px, "height": height_px, "x0": x0, "x_per_m": x1 - x0,
                 "y0": height_px - y0, "y_per_m": -(y1 - y0)}
    return buffer.getvalue(), transform


def render_page(log: FlightLog) -> str:
    png, transform = map_png(log)
    data = page_data(log)
    data["map"] = transform
    # "</" inside a <script> would end it early
    data_json = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return _PAGE.format(title=html.escape(f"{log.name}: flight log"),
                        heading=html.escape(f"{log.name}: {log.summary['outcome']}"),
                        png=base64.b64encode(png).decode("ascii"),
                        report=html.escape(report(log)),
                        data=data_json, style=_STYLE, script=_SCRIPT)


def save_html(log: FlightLog, path: Path) -> None:
    Path(path).write_text(render_page(log), encoding="utf-8")


_STYLE = """
body { font-family: sans-serif; margin: 1em; color: #222; }
#top { display: flex; gap: 1em; align-items: flex-start; flex-wrap: wrap; }
#map { position: relative; flex: 0 0 auto; }
#map img { width: 900px; display: block; }
#overlay { position: absolute; left: 0; top: 0; width: 900px; pointer-events: none; }
#controls { margin: 0.5em 0; display: flex; gap: 0.6em; align-items: center; }
#slider { width: 700px; }
#clock { font-family: monospace; min-width: 22em; }
pre { font-size: 12px; line-height: 1.3; background: #f7f7f7; padding: 0.6em; margin: 0; }
#tree .SUCCESS { color: green; } #tree .FAILURE { color: red; } #tree .RUNNING { color: blue; }
#tree .INVALID { color: darkgoldenrod; } #tree .idle { color: #888; } #tree .msg { color: #555; }
#board { max-width: 40em; white-space: pre-wrap; word-break: break-all; }
#tree { margin-top: 1em; }
details { margin-top: 1em; }
"""

_SCRIPT = r"""
"use strict";
const D = JSON.parse(document.getElementById("flight-data").textContent);
const N = D.times.length, K = 200;     // a checkpoint of the whole state every K ticks
const slider = document.getElementById("slider");
slider.max = N - 1;

// Rebuilding a tick: start from the checkpoint before it and apply the changes up to it.
const checkpoints = [];
(function buildCheckpoints() {
  const status = D.nodes.map(() => 0), message = D.nodes.map(() => 0), board = {};
  let c = 0, b = 0;
  for (let cp = 0; cp * K < N; cp++) {
    const upto = cp * K;           // state before tick `upto`
    while (c < D.changes.length && D.changes[c] < upto) {
      status[D.changes[c + 1]] = D.changes[c + 2]; message[D.changes[c + 1]] = D.changes[c + 3]; c += 4;
    }
    while (b < D.board.length && D.board[b][0] < upto) { Object.assign(board, D.board[b][1]); b++; }
    checkpoints.push({status: status.slice(), message: message.slice(), board: Object.assign({}, board), c: c, b: b});
  }
})();

function stateAt(i) {
  const cp = checkpoints[Math.floor(i / K)];
  const status = cp.status.slice(), message = cp.message.slice(), board = Object.assign({}, cp.board);
  for (let c = cp.c; c < D.changes.length && D.changes[c] <= i; c += 4) {
    status[D.changes[c + 1]] = D.changes[c + 2]; message[D.changes[c + 1]] = D.changes[c + 3];
  }
  for (let b = cp.b; b < D.board.length && D.board[b][0] <= i; b++) Object.assign(board, D.board[b][1]);
  let lo = 0, hi = D.ticked.length - 1, visited = [];
  while (lo <= hi) {             // the last ticked-set change at or before i
    const mid = (lo + hi) >> 1;
    if (D.ticked[mid][0] <= i) { visited = D.ticked[mid][1]; lo = mid + 1; } else hi = mid - 1;
  }
  return {status, message, board, visited: new Set(visited)};
}

const children = D.nodes.map(() => []);
D.nodes.forEach((node, id) => { if (node[2] !== null) children[node[2]].push(id); });

function esc(text) {
  return String(text).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;");
}

function treeHtml(state) {
  const lines = [];
  (function line(id, depth) {
    const [name, type] = D.nodes[id];
    const status = D.statuses[state.status[id]], message = D.messages[state.message[id]];
    let text = " ".repeat(4 * depth) + esc(D.type_symbols[type] || "-->") + " ";
    if (state.visited.has(id)) {
      text += esc(name) + ' [<span class="' + status + '">' + esc(D.status_symbols[status]) + "</span>]";
      if (message) text += ' <span class="msg">-- ' + esc(message) + "</span>";
    } else if (status === "RUNNING") {
      text += '<span class="idle">' + esc(name) + '</span> [<span class="RUNNING">*</span>]';
    } else {
      text += '<span class="idle">' + esc(name) + "</span>";
    }
    lines.push(text);
    children[id].forEach((child) => line(child, depth + 1));
  })(D.root, 0);
  return lines.join("\n");
}

function boardText(board) {
  const keys = Object.keys(board).sort();
  const width = Math.max(0, ...keys.map((k) => k.length));
  return "Blackboard Data\n" + keys.map((k) => "    " + k.padEnd(width) + " : " + JSON.stringify(board[k])).join("\n");
}

// The overlay's viewBox is the PNG's pixels: (east, north) metres map to them linearly.
const overlay = document.getElementById("overlay");
overlay.setAttribute("viewBox", "0 0 " + D.map.width + " " + D.map.height);
function px(ned) { return [D.map.x0 + D.map.x_per_m * ned[1], D.map.y0 + D.map.y_per_m * ned[0]]; }

function drawOverlay(board) {
  const shapes = [];
  const plan = board["/planner/plan"];
  if (plan && plan.waypoints_ned) {
    const points = plan.waypoints_ned.map((w) => px(w).join(",")).join(" ");
    shapes.push('<polyline points="' + points + '" fill="none" stroke="#00b5d8" stroke-width="3" opacity="0.9"/>');
  }
  Object.keys(board).filter((k) => k.startsWith("/targets/")).forEach((key) => {
    const target = board[key];
    if (!target || !target.goal_ned || target.state === "lost") return;
    const [x, y] = px(target.goal_ned);
    shapes.push('<circle cx="' + x + '" cy="' + y + '" r="7" fill="none" stroke="black" stroke-width="2"/>' +
                '<text x="' + (x + 9) + '" y="' + (y - 6) + '" font-size="12">' +
                esc(key.slice(9) + " (" + target.state + ")") + "</text>");
  });
  const ned = board["/vehicle/position_ned"];
  if (ned) {
    const [x, y] = px(ned);
    shapes.push('<circle id="vehicle" cx="' + x + '" cy="' + y + '" r="7" fill="#ff00c8" stroke="white"' +
                ' stroke-width="2"/>');
  }
  overlay.innerHTML = shapes.join("");
}

function show(i) {
  const state = stateAt(i);
  document.getElementById("tree").innerHTML = treeHtml(state);
  document.getElementById("board").textContent = boardText(state.board);
  const step = state.board["/mission/step"] || "preflight";
  document.getElementById("clock").textContent =
    "+" + D.times[i].toFixed(1) + " s  tick " + i + " of " + (N - 1) + "  " + step;
  document.body.dataset.tick = i;
  drawOverlay(state.board);
}

slider.addEventListener("input", () => show(Number(slider.value)));
let timer = null;
document.getElementById("play").addEventListener("click", (event) => {
  if (timer) { clearInterval(timer); timer = null; event.target.textContent = "play"; return; }
  event.target.textContent = "pause";
  timer = setInterval(() => {
    if (Number(slider.value) >= N - 1) {
      clearInterval(timer); timer = null; event.target.textContent = "play"; return;
    }
    slider.value = Number(slider.value) + 2;
    slider.dispatchEvent(new Event("input"));
  }, 40);
});

function tickAt(seconds) {       // the last tick at or before `seconds` after the first
  let lo = 0, hi = N - 1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (D.times[mid] <= seconds) lo = mid; else hi = mid - 1; }
  return lo;
}
const start = /[#&]t=([0-9.]+)/.exec(location.hash);
slider.value = start ? tickAt(Number(start[1])) : 0;
slider.dispatchEvent(new Event("input"));
"""

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>{style}</style>
</head>
<body>
<h2>{heading}</h2>
<div id="controls">
  <button id="play">play</button>
  <input type="range" id="slider" min="0" max="0" value="0" step="1">
  <span id="clock"></span>
</div>
<div id="top">
  <div id="map">
    <img id="map-img" alt="map of the flight" src="data:image/png;base64,{png}"><svg id="overlay"></svg>
  </div>
  <pre id="board"></pre>
</div>
<pre id="tree"></pre>
<details><summary>Report</summary><pre id="report">{report}</pre></details>
<script id="flight-data" type="application/json">{data}</script>
<script>{script}</script>
</body>
</html>
"""
