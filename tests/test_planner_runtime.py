"""The runtime planner without torch: what a dry run, ``launch`` and ``plan`` import, and the shipped network.

``tests/data/planner_view.*`` is one detour view of the test split (image, depth, start and goal
pixels, camera pose), so these tests plan a real scene with the shipped weights.
"""
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"

# A meta-path finder that refuses torch as an uninstalled package would, installed before anything
# else is imported.
BLOCK_TORCH = textwrap.dedent("""
    import sys
    class _NoTorch:
        def find_spec(self, name, path=None, target=None):
            if name == "torch" or name.startswith("torch."):
                raise ModuleNotFoundError("torch is blocked in this process", name="torch")
            return None
    sys.meta_path.insert(0, _NoTorch())
""")


def _run_without_torch(body: str) -> subprocess.CompletedProcess:
    code = BLOCK_TORCH + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[1])


@pytest.mark.slow
def test_runtime_imports_and_plans_with_torch_blocked(tmp_path):
    view = json.loads((DATA / "planner_view.json").read_text())
    start = ",".join(str(x) for x in view["start_px"])
    goal = ",".join(str(x) for x in view["goal_px"])
    out = tmp_path / "plan.json"
    done = _run_without_torch(f"""
        import importlib
        # What the dry run, launch and plan commands import, down to the approach planner.
        for name in ("mission.cli", "mission.commands.dry_run", "mission.commands.launch", "mission.commands.plan",
                     "mission.dryrun", "mission.flight_setup", "mission.perception_loop", "mission.planning",
                     "planner.api"):
            importlib.import_module(name)
        from mission.cli import main
        code = main(["plan", "--image", {str(DATA / "planner_view.png")!r}, "--start", {start!r},
                     "--goal", {goal!r}, "--out", {str(out)!r}])
        assert code == 0, code
        assert not any(m == "torch" or m.startswith("torch.") for m in sys.modules)
        print("ok")
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("ok")
    plan = json.loads(out.read_text())
    assert plan["sampler"] == "ddim2" and plan["source"] == "diffusion"
    assert np.allclose(plan["path_px"][0], view["start_px"], atol=0.01)
    assert np.allclose(plan["path_px"][-1], view["goal_px"], atol=0.01)


def test_blocked_torch_is_really_blocked():
    done = _run_without_torch("import torch")
    assert done.returncode != 0 and "torch is blocked" in done.stderr


def test_torch_backend_without_torch_is_one_line_exit_2():
    view = json.loads((DATA / "planner_view.json").read_text())
    done = _run_without_torch(f"""
        import sys
        from mission.cli import main
        sys.exit(main(["plan", "--image", {str(DATA / "planner_view.png")!r}, "--backend", "torch",
                       "--start", "32,63", "--goal", "{view['goal_px'][0]},{view['goal_px'][1]}"]))
    """)
    assert done.returncode == 2, done.stderr
    assert "pip install -e '.[train]'" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def _view():
    import cv2

    from perception.camera import CameraPose
    from planner.dataset import planner_intrinsics
    from planner.depth_astar import CameraView

    view = json.loads((DATA / "planner_view.json").read_text())
    rgb = cv2.cvtColor(cv2.imread(str(DATA / "planner_view.png")), cv2.COLOR_BGR2RGB)
    pose = CameraPose(np.array(view["camera_position_ned"]), np.array(view["camera_world_from_camera"]))
    return (rgb, np.array(view["start_px"]), np.array(view["goal_px"]), np.load(DATA / "planner_view_depth.npy"),
            CameraView(planner_intrinsics(), pose))


def test_shipped_onnx_network_matches_the_torch_module():
    pytest.importorskip("torch")
    from planner.api import Planner

    rgb, start, goal, _, _ = _view()
    onnx_plan = Planner.from_weights("onnx", steps=2, seed=3).plan(rgb, start, goal)
    torch_plan = Planner.from_weights("torch", steps=2, seed=3).plan(rgb, start, goal)
    assert np.abs(onnx_plan.mask - torch_plan.mask).max() < 1e-3


def test_shipped_planner_with_depth_returns_a_collision_free_plan():
    from planner.api import Planner
    from planner.depth_astar import DepthFloor
    from planner.project import collides, pixels_to_floor_ned

    rgb, start, goal, depth_m, view = _view()
    plan = Planner.from_weights().plan(rgb, start, goal, depth_m, view)
    assert plan.collision_free is True and plan.source in ("diffusion", "astar")
    ends_ned = pixels_to_floor_ned(np.stack([start, goal]), view.intrinsics, view.pose, depth_m)
    grids = DepthFloor(depth_m, view, ends_ned[0, :2], ends_ned[1, :2], 0.3, 0.1).grids
    floor_ned = pixels_to_floor_ned(plan.path_px, view.intrinsics, view.pose, depth_m)
    assert any(not collides(floor_ned[:, :2], grid) for grid in grids)
