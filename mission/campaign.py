"""A campaign: the same mission dry-run N times with seeded faults, scored and tabulated.

Each run is its own process with its own built-in SITL on its own loopback port (port 0: the
system picks a free one), so runs share nothing but the CPU. Run ``k`` uses seed ``first_seed +
k`` for everything random: the fault plan's windows and directions, the camera and the
detector. After the flight the log directory is checked against the safety invariants
(:mod:`mission.invariants`) and the failure, if any, is put down to a cause. The paper's
causes come first: perception loss, controller tracking, communication dropout.

Results: ``results.csv`` (one row a run), ``campaign.md`` (the table), ``campaign.png`` (the
figure) and ``campaign.json`` in the output directory, each run's logs under ``runs/``.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import multiprocessing
import re
import shutil
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from mission.statuslog import TLOG, TREE_LOG

log = logging.getLogger(__name__)

PERCEPTION_LOSS = "perception loss"
CONTROLLER_TRACKING = "controller tracking"
COMMUNICATION_DROPOUT = "communication dropout"
COMMAND_REJECTED = "command rejected"
LOW_BATTERY = "low battery"
GEOFENCE = "geofence breach"
PREFLIGHT = "preflight refused"
OUT_OF_TIME = "out of time"
COLLISION = "collision"
NO_WAY = "no way through"      # the obstacles the camera showed left no route
BACKED_OFF = "backed off the stand-off"   # an approach found itself inside it, backed off and failed
WRONG_TARGET = "wrong target"  # an approach ended far from the true person: it closed in on something else
CRASH = "software error"
CAUSES = (PERCEPTION_LOSS, CONTROLLER_TRACKING, COMMUNICATION_DROPOUT, COMMAND_REJECTED, LOW_BATTERY,
          GEOFENCE, PREFLIGHT, OUT_OF_TIME, NO_WAY, BACKED_OFF, WRONG_TARGET, COLLISION, CRASH)
KEEP_LOGS = ("all", "failed", "none")
# What a run's bulky logs are: kept only where someone will read them.
BULKY_LOGS = (TREE_LOG, TLOG)
PERCEPTION_WORDS = ("no goal", "unseen", "found", "coast", "lost", "blind")


@dataclass(frozen=True)
class CampaignConfig:
    mission_path: Path | None            # None: generated missions (``worlds``)
    runs: int
    faults: str = "default"
    jobs: int = 1
    out_dir: Path = Path("runs/campaign")
    speedup: float = 20.0
    first_seed: int = 0
    keep_logs: str = "failed"
    max_duration_s: float = 1800.0
    max_wall_s: float | None = None      # stop starting runs after this many wall seconds
    detector: str | None = None          # the mission's perception.detector replaced by this one
    # generated handover missions, (family, count) each (mission.scenarios), instead of one mission
    worlds: tuple[tuple[str, int], ...] = ()
    # an autopilot started per run from this command template (mission.external_sitl) instead
    # of the built-in SITL in the run's process
    sitl_cmd: str | None = None

    def specs(self) -> list[RunSpec]:
        """Every run: the mission's seeds, or each family's scenarios (seed k of a family is its
        k-th scenario, flown with fault seed k)."""
        if not self.worlds:
            return [RunSpec(seed) for seed in range(self.first_seed, self.first_seed + self.runs)]
        return [RunSpec(self.first_seed + k, family) for family, count in self.worlds for k in range(count)]


@dataclass(frozen=True)
class RunSpec:
    seed: int
    family: str | None = None     # a generated scenario of this world family, or the campaign's mission

    @property
    def name(self) -> str:
        return f"seed-{self.seed:04d}" if self.family is None else f"{self.family}-{self.seed:04d}"


@dataclass
class RunResult:
    seed: int
    outcome: str
    cause: str | None
    reason: str | None
    duration_s: float
    wall_s: float
    violations: list[dict] = field(default_factory=list)
    log_dir: str = ""
    world: str = ""                        # the generated scenario's family ("" for the campaign's mission)
    closest_person_m: float | None = None  # the true closest horizontal approach to anyone
    closest_obstacle_m: float | None = None

    @property
    def succeeded(self) -> bool:
        return self.outcome == "succeeded"


def classify(summary: dict) -> str | None:
    """The cause of a failed flight from its summary (None when it succeeded)."""
    outcome = summary.get("outcome")
    if outcome == "succeeded":
        return None
    if outcome == "crashed":
        return COLLISION
    if outcome == "missed":
        return WRONG_TARGET
    reason = (summary.get("reason") or "").lower()
    if outcome == "link lost" or re.search(r"\blink\b|(\b|_)ack\b|timed out waiting", reason):
        return COMMUNICATION_DROPOUT
    if "battery" in reason:
        return LOW_BATTERY
    if "geofence" in reason:
        return GEOFENCE
    if "rejected" in reason or "mav_result" in reason:
        return COMMAND_REJECTED
    if outcome == "interrupted":
        return OUT_OF_TIME
    failed = next((s for s in summary.get("steps", []) if s.get("result") == "failed"), None)
    if failed is None:
        return PREFLIGHT if "refused" in reason else CONTROLLER_TRACKING
    message = (failed.get("message") or "").lower()
    if failed.get("kind") == "find" or any(word in message for word in PERCEPTION_WORDS):
        return PERCEPTION_LOSS
    if "no way" in message:
        return NO_WAY
    if "backed off" in message:
        return BACKED_OFF
    return CONTROLLER_TRACKING


def run_one(config: CampaignConfig, seed: RunSpec | int) -> RunResult:
    """One seeded dry run with its faults, checked against the invariants (runs in a worker)."""
    from common.errors import InputError
    from mission.dryrun import dry_run
    from mission.invariants import check_flight, violations_to_json
    from mission.loader import load_mission
    from mission.scenarios import handover_scenario
    from sim.faults_config import load_fault_profile

    spec = RunSpec(seed) if isinstance(seed, int) else seed
    seed = spec.seed
    logging.getLogger().setLevel(logging.WARNING)
    log_dir = Path(config.out_dir) / "runs" / spec.name
    if log_dir.exists():
        shutil.rmtree(log_dir)
    if spec.family is not None:   # the scenario's files stay beside its logs: the run can be flown again
        mission_path = handover_scenario(spec.family, seed).write(log_dir / "scenario")
    elif config.mission_path is not None:
        mission_path = config.mission_path
    else:
        raise ValueError("a campaign run needs a mission or a world family")
    mission = load_mission(mission_path)
    if config.detector is not None:
        mission = dataclasses.replace(mission, perception=dataclasses.replace(mission.perception,
                                                                              detector=config.detector))
    plan = load_fault_profile(config.faults, seed, mission.faults, str(mission.path))
    began = time.monotonic()
    try:
        if config.sitl_cmd is None:
            summary = dry_run(mission, log_dir, speedup=config.speedup, seed=seed, faults=plan,
                              max_duration_s=config.max_duration_s)
        else:
            summary = _fly_external(config, mission, log_dir, seed, plan)
    except InputError:
        raise
    except Exception as error:  # noqa: BLE001 - one broken run must not end the campaign
        log.warning("seed %d: %s: %s", seed, type(error).__name__, error)
        cause = COMMUNICATION_DROPOUT if type(error).__module__ == "flight.errors" else CRASH
        return RunResult(seed, "error", cause, f"{type(error).__name__}: {error}", 0.0,
                         time.monotonic() - began, [], str(log_dir), spec.family or "")
    violations = violations_to_json(check_flight(log_dir, mission))
    closest_people = summary.get("closest_horizontal_approach_m") or {}
    closest_obstacle = summary.get("closest_obstacle")
    result = RunResult(seed, summary["outcome"], classify(summary), summary.get("reason"),
                       float(summary["duration_s"]), time.monotonic() - began, violations, str(log_dir),
                       spec.family or "", min(closest_people.values()) if closest_people else None,
                       closest_obstacle["distance_m"] if closest_obstacle else None)
    (log_dir / "invariants.json").write_text(json.dumps(violations, indent=1), encoding="utf-8")
    if config.keep_logs == "none" or (config.keep_logs == "failed" and result.succeeded and not violations):
        for name in BULKY_LOGS:
            (log_dir / name).unlink(missing_ok=True)
    return result


def _fly_external(config: CampaignConfig, mission, log_dir: Path, seed: int, plan) -> dict:
    """One run against an autopilot of its own, started from ``config.sitl_cmd``: it gets the
    mission's parameters and the faults it can take as parameters (the wind, as ArduPilot's
    SIM_WIND_*); the camera's and the detector's faults act on the executive's side as always.
    The link's and the estimate's faults need the built-in SITL in the run's process."""
    from mission.commands.sitl_params import home_text, parameter_file
    from mission.dryrun import dry_run
    from mission.external_sitl import external_sitl, instance_lock
    from sim.sitl.config import SitlConfig

    assert config.sitl_cmd is not None and mission.world_path is not None
    log_dir.mkdir(parents=True, exist_ok=True)
    params_path = log_dir / "autopilot.parm"
    lines = [parameter_file(mission, "ardupilot", str(mission.path))]
    wind_n, wind_e, _ = plan.wind_ned_mps if plan is not None else (0.0, 0.0, 0.0)
    if wind_n or wind_e:      # SIM_WIND_DIR: where the wind comes from, degrees
        lines.append(f"SIM_WIND_SPD       {math.hypot(wind_n, wind_e):.3f}\n"
                     f"SIM_WIND_DIR       {math.degrees(math.atan2(-wind_e, -wind_n)) % 360:.1f}\n")
    params_path.write_text("".join(lines), encoding="utf-8")
    with instance_lock(Path(config.out_dir) / "instances") as instance, \
            external_sitl(config.sitl_cmd, instance=instance, speedup=config.speedup, params_path=params_path,
                          home=home_text(SitlConfig()), world_path=Path(mission.world_path),
                          log_path=log_dir / "autopilot.log") as url:
        return dry_run(mission, log_dir, connect=url, speedup=config.speedup, seed=seed, faults=plan,
                       max_duration_s=config.max_duration_s)


def run_campaign(config: CampaignConfig, progress: bool = True) -> list[RunResult]:
    """All the runs, ``config.jobs`` at a time, with a progress bar; results in seed order."""
    from tqdm import tqdm

    specs = config.specs()
    results: list[RunResult] = []
    began = time.monotonic()
    # Fresh interpreters: the SITL and the executive run threads, which fork would not carry.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=config.jobs, mp_context=context) as pool, \
            tqdm(total=len(specs), desc="campaign", unit="run", disable=not progress) as bar:
        pending = {pool.submit(run_one, config, spec) for spec in specs}
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for future in done:
                results.append(future.result())
                bar.set_postfix(ok=sum(r.succeeded for r in results), failed=sum(not r.succeeded for r in results))
                bar.update()
            if config.max_wall_s is not None and time.monotonic() - began > config.max_wall_s:
                # Out of time: runs not started are dropped, the ones in flight are finished.
                not_started = {future for future in pending if future.cancel()}
                if not_started:
                    log.warning("campaign out of time: %d runs not started", len(not_started))
                pending -= not_started
    order = {(spec.family or "", spec.seed): index for index, spec in enumerate(specs)}
    return sorted(results, key=lambda r: order[(r.world, r.seed)])


# --- the tables and the figure ------------------------------------------------------------------

def aggregate(results: list[RunResult]) -> dict:
    runs = len(results)
    successes = [r for r in results if r.succeeded]
    causes = Counter(r.cause for r in results if not r.succeeded)
    violations = Counter(v["invariant"] for r in results for v in r.violations)
    times = np.array([r.duration_s for r in successes]) if successes else np.array([np.nan])
    return {
        "runs": runs,
        "seeds": [min(r.seed for r in results), max(r.seed for r in results)] if results else [],
        "successes": len(successes),
        "success_rate": len(successes) / runs if runs else float("nan"),
        "failures_by_cause": {cause: causes[cause] for cause in CAUSES if causes[cause]},
        "runs_with_violations": sum(bool(r.violations) for r in results),
        "violations_by_invariant": dict(violations),
        "mission_time_s": {"median": float(np.median(times)), "p90": float(np.percentile(times, 90)),
                           "min": float(np.min(times)), "max": float(np.max(times))},
        "wall_s_per_run": float(np.mean([r.wall_s for r in results])) if results else float("nan"),
        "closest_person_m": _spread([r.closest_person_m for r in results]),
        "closest_obstacle_m": _spread([r.closest_obstacle_m for r in results]),
    }


def _spread(values: list[float | None]) -> dict:
    """min / 10th percentile / median / max of the values known (NaN when none is)."""
    known = np.array([v for v in values if v is not None], dtype=float)
    if not len(known):
        return {"min": float("nan"), "p10": float("nan"), "median": float("nan"), "max": float("nan")}
    return {"min": float(known.min()), "p10": float(np.percentile(known, 10)),
            "median": float(np.median(known)), "max": float(known.max())}


def by_world(results: list[RunResult]) -> dict[str, dict]:
    """The aggregate of each generated world family's runs."""
    families = list(dict.fromkeys(r.world for r in results if r.world))
    return {family: aggregate([r for r in results if r.world == family]) for family in families}


def write_results(config: CampaignConfig, results: list[RunResult], wall_s: float) -> dict:
    """Write ``results.csv``, ``campaign.md``, ``campaign.png`` and ``campaign.json``; return the aggregate."""
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["world", "seed", "outcome", "cause", "reason", "mission_time_s", "wall_s",
                         "closest_person_m", "closest_obstacle_m", "violations", "log_dir"])
        for r in results:
            writer.writerow([r.world, r.seed, r.outcome, r.cause or "", r.reason or "", f"{r.duration_s:.1f}",
                             f"{r.wall_s:.1f}", _metres(r.closest_person_m), _metres(r.closest_obstacle_m),
                             "; ".join(f"{v['invariant']}: {v['detail']}" for v in r.violations), r.log_dir])
    totals = aggregate(results)
    worlds = by_world(results)
    if worlds:
        totals["by_world"] = worlds
    totals["campaign_wall_s"] = wall_s
    (out / "campaign.json").write_text(json.dumps({"config": _jsonable(asdict(config)), "totals": totals,
                                                   "runs": [asdict(r) for r in results]}, indent=1),
                                       encoding="utf-8")
    (out / "campaign.md").write_text(markdown_table(config, totals), encoding="utf-8")
    plot(results, totals, out / "campaign.png", title=f"{_what(config)}, faults {config.faults}")
    return totals


def _what(config: CampaignConfig) -> str:
    if config.mission_path is not None:
        return Path(config.mission_path).stem
    return "generated " + ", ".join(f"{family}:{count}" for family, count in config.worlds)


def _metres(value: float | None) -> str:
    return "" if value is None else f"{value:.2f}"


def markdown_table(config: CampaignConfig, totals: dict) -> str:
    times = totals["mission_time_s"]
    rows = [
        ("mission", f"`{config.mission_path}`" if config.mission_path is not None else _what(config)),
        ("fault profile", f"`{config.faults}`"),
        ("detector", f"`{config.detector}` (the mission's replaced)" if config.detector else "the mission's"),
        ("autopilot", f"`{config.sitl_cmd}`, one a run" if config.sitl_cmd else "the built-in SITL, in lockstep"),
        ("runs (seeds)", f"{totals['runs']} of {config.runs} asked ({'..'.join(map(str, totals['seeds']))})"),
        ("success rate", f"{100 * totals['success_rate']:.1f}% ({totals['successes']}/{totals['runs']})"),
    ]
    for cause in CAUSES:
        if cause in totals["failures_by_cause"]:
            rows.append((f"failures: {cause}", str(totals["failures_by_cause"][cause])))
    rows.append(("runs with safety violations", str(totals["runs_with_violations"])))
    for name, count in sorted(totals["violations_by_invariant"].items()):
        rows.append((f"violations: {name}", str(count)))
    person, obstacle = totals["closest_person_m"], totals["closest_obstacle_m"]
    rows += [
        ("closest approach to a person (min / p10 / median)",
         f"{person['min']:.2f} / {person['p10']:.2f} / {person['median']:.2f} m"),
        ("closest approach to an obstacle (min / p10 / median)",
         f"{obstacle['min']:.2f} / {obstacle['p10']:.2f} / {obstacle['median']:.2f} m"),
        ("mission time, successful runs (median / p90 / max)",
         f"{times['median']:.1f} / {times['p90']:.1f} / {times['max']:.1f} s"),
        ("wall time per run (mean), speed-up", f"{totals['wall_s_per_run']:.1f} s, {config.speedup:g}x"),
        ("campaign wall time, jobs", f"{totals['campaign_wall_s']:.0f} s, {config.jobs}"),
    ]
    table = "| | |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in rows)
    if totals.get("by_world"):
        table += ("\n| world | runs | success | failures (cause: runs) | runs with violations | "
                  "closest person min / median | closest obstacle min / median |\n|---|---|---|---|---|---|---|\n")
        for family, part in totals["by_world"].items():
            causes = ", ".join(f"{cause}: {n}" for cause, n in part["failures_by_cause"].items()) or "none"
            person, obstacle = part["closest_person_m"], part["closest_obstacle_m"]
            table += (f"| {family} | {part['runs']} | {100 * part['success_rate']:.0f}% | {causes} | "
                      f"{part['runs_with_violations']} | {person['min']:.2f} / {person['median']:.2f} m | "
                      f"{obstacle['min']:.2f} / {obstacle['median']:.2f} m |\n")
    return table


def plot(results: Iterable[RunResult], totals: dict, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = list(results)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    labels = ["succeeded", *totals["failures_by_cause"], *(f"violation: {k}" for k in totals["violations_by_invariant"])]
    counts = [totals["successes"], *totals["failures_by_cause"].values(), *totals["violations_by_invariant"].values()]
    colours = ["tab:green"] + ["tab:orange"] * len(totals["failures_by_cause"]) + ["tab:red"] * len(totals["violations_by_invariant"])
    left.barh(labels, counts, color=colours)
    left.invert_yaxis()
    left.set_xlabel("runs")
    left.set_title(f"{title}: {100 * totals['success_rate']:.1f}% of {totals['runs']}")
    times = [r.duration_s for r in results if r.succeeded]
    if times:
        right.hist(times, bins=min(20, max(5, len(times) // 3)), color="tab:blue")
    right.set_xlabel("mission time of successful runs (simulated s)")
    right.set_ylabel("runs")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _jsonable(data: dict) -> dict:
    return {k: str(v) if isinstance(v, Path) else v for k, v in data.items()}
