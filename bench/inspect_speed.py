"""How long ``humandiffusion inspect`` takes on a log, and how big what it writes is.

``python bench/inspect_speed.py LOG_DIR`` times each part on that log directory (reading the
status log into changes, the text report, ``--at``, ``--plot``, ``--html``, ``--btlog``) as CPU
time of this process and wall-clock time, and prints a Markdown table with the sizes of the
status log and of the files written.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mission.inspect.btlog import save_btlog  # noqa: E402
from mission.inspect.html import save_html  # noqa: E402
from mission.inspect.logdir import open_log_dir  # noqa: E402
from mission.inspect.plot import save_plot  # noqa: E402
from mission.inspect.report import at_time, report  # noqa: E402
from mission.statuslog import tree_log_path  # noqa: E402


def timed(what: str, rows: list, fn, *args):
    cpu_s, wall_s = time.process_time(), time.perf_counter()
    result = fn(*args)
    rows.append((what, time.process_time() - cpu_s, time.perf_counter() - wall_s))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log_dir", type=Path)
    args = parser.parse_args()
    rows: list = []
    log = timed("read the status log", rows, open_log_dir, args.log_dir)
    timed("track from the tlog", rows, lambda: log.track)
    timed("report", rows, report, log)
    timed("--at (middle of the flight)", rows, at_time, log, (log.history.times_s[-1] - log.history.times_s[0]) / 2)
    with tempfile.TemporaryDirectory() as out:
        out = Path(out)
        timed("--plot", rows, save_plot, log, out / "map.png")
        timed("--html", rows, save_html, log, out / "page.html")
        timed("--btlog", rows, save_btlog, log, out / "run.btlog")
        sizes = {name: (out / name).stat().st_size for name in ("map.png", "page.html", "run.btlog")}
    history = log.history
    print(f"{log.name}: {len(history.times_s)} ticks, {len(history.nodes)} nodes, "
          f"{history.times_s[-1] - history.times_s[0]:.0f} s of mission time\n")
    print("| step | CPU s | wall s |\n|---|---|---|")
    for what, cpu_s, wall_s in rows:
        print(f"| {what} | {cpu_s:.2f} | {wall_s:.2f} |")
    print("\n| file | size |\n|---|---|")
    tree_log = tree_log_path(args.log_dir)
    assert tree_log is not None
    print(f"| {tree_log.name} (input) | {tree_log.stat().st_size / 1e6:.2f} MB |")
    for name, size in sizes.items():
        print(f"| {name} | {size / 1e3:.0f} kB |")


if __name__ == "__main__":
    main()
