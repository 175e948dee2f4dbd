"""A*, the noise schedule, the UNet's shapes, inpainting and mask → path."""
import math

import numpy as np
import pytest
import torch

from planner.grid_path import shortest_path, path_length, segment_is_free, shortcut
from planner.masks import gaussian_blob, mask_x0, trajectory_mask, to_diffusion
from planner.model import ConditionalUNet, UNetConfig, parameter_bytes
from planner.path_from_mask import path_from_mask
from planner.sampling import ddim_sample, ddim_steps, ddpm_sample
from planner.schedule import NoiseSchedule, squared_cosine_betas


def _brute_force_shortest(grid, start, goal):
    """Bellman-Ford-style relaxation over all cells (the same no-corner-cutting moves)."""
    rows, cols = grid.shape
    dist = np.full(grid.shape, np.inf)
    dist[start] = 0.0
    for _ in range(rows * cols):
        changed = False
        for r in range(rows):
            for c in range(cols):
                if grid[r, c] or not np.isfinite(dist[r, c]):
                    continue
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        nr, nc = r + dr, c + dc
                        if (dr or dc) and 0 <= nr < rows and 0 <= nc < cols and not grid[nr, nc]:
                            if dr and dc and (grid[r + dr, c] or grid[r, c + dc]):
                                continue
                            nd = dist[r, c] + math.hypot(dr, dc)
                            if nd < dist[nr, nc] - 1e-12:
                                dist[nr, nc], changed = nd, True
        if not changed:
            break
    return dist[goal]


def test_shortest_path_is_optimal_on_random_small_grids():
    rng = np.random.default_rng(3)
    for _ in range(15):
        grid = rng.random((9, 11)) < 0.3
        grid[0, 0] = grid[8, 10] = False
        cells = shortest_path(grid, (0, 0), (8, 10))
        best = _brute_force_shortest(grid, (0, 0), (8, 10))
        if cells is None:
            assert not np.isfinite(best)
            continue
        assert not grid[cells[:, 0], cells[:, 1]].any()
        assert np.abs(np.diff(cells, axis=0)).max() == 1
        assert path_length(cells) == pytest.approx(best)


def test_shortest_path_goes_around_a_wall_and_refuses_blocked_goals():
    grid = np.zeros((10, 10), dtype=bool)
    grid[1:10, 5] = True
    cells = shortest_path(grid, (9, 0), (9, 9))
    assert cells[0].tolist() == [9, 0] and cells[-1].tolist() == [9, 9]
    assert cells[:, 0].min() == 0  # over the top of the wall
    assert shortest_path(grid, (9, 0), (5, 5)) is None


def test_shortest_path_with_a_cost_map_takes_the_cheapest_path_and_keeps_the_only_passage():
    grid = np.zeros((11, 21), dtype=bool)
    costly = np.zeros(grid.shape)
    costly[3:8, 5:16] = 5.0  # a band across the straight line, with free floor round it
    assert shortest_path(grid, (5, 0), (5, 20))[:, 0].tolist() == [5] * 21  # no cost map: straight
    around = shortest_path(grid, (5, 0), (5, 20), extra_cost=costly)
    assert not (costly[around[:, 0], around[:, 1]] > 0).any()  # round the band
    grid[:, 10] = True
    grid[5, 10] = False  # the only gap is inside the costly band: the path still takes it
    through = shortest_path(grid, (5, 0), (5, 20), extra_cost=costly)
    assert through is not None and [5, 10] in through.tolist()


def test_shortcut_makes_a_taut_path_that_stays_free():
    grid = np.zeros((30, 30), dtype=bool)
    grid[10:20, 12:15] = True
    cells = shortest_path(grid, (29, 0), (0, 20))
    taut = shortcut(grid, cells)
    assert taut[0].tolist() == [29, 0] and taut[-1].tolist() == [0, 20]
    assert len(taut) < len(cells) / 4
    assert all(segment_is_free(grid, a, b) for a, b in zip(taut[:-1], taut[1:]))
    assert path_length(taut) <= path_length(cells) + 1e-9


def test_squared_cosine_schedule_properties():
    betas = squared_cosine_betas(100)
    schedule = NoiseSchedule.squared_cosine(100)
    assert betas.shape == (100,) and (betas > 0).all() and (betas <= 0.999).all()
    assert (betas[1:] >= betas[:-1] - 1e-12).all()  # noise added grows with t
    a_bar = schedule.alphas_cumprod
    assert a_bar[0] > 0.999 and a_bar[-1] < 1e-3 and (a_bar[1:] < a_bar[:-1]).all()
    x0 = np.ones((2000, 1, 1, 1), np.float32)
    noise = np.random.default_rng(0).standard_normal((2000, 1, 1, 1))
    x_t = schedule.q_sample(x0, np.full(2000, 50), noise)
    assert float(x_t.mean()) == pytest.approx(float(np.sqrt(a_bar[50])), abs=0.05)
    assert float(x_t.var()) == pytest.approx(float(1 - a_bar[50]), abs=0.05)


def test_unet_shapes_and_size_fit_cpu_budget():
    model = ConditionalUNet(UNetConfig())
    out = model.predict_x0(torch.randn(2, 3, 64, 64), torch.randn(2, 5, 64, 64), torch.tensor([0, 99]), 100)
    assert out.shape == (2, 3, 64, 64)
    assert parameter_bytes(model) < 5e6


def test_masks_have_blobs_at_the_endpoints_and_a_line_between():
    start, goal = np.array([32.3, 63.5]), np.array([10.5, 12.5])
    mask = mask_x0(start, goal, np.stack([start, goal]))
    assert mask.shape == (3, 64, 64) and mask.min() >= 0 and mask.max() <= 1
    assert np.unravel_index(mask[0].argmax(), (64, 64)) == (63, 32)
    assert np.unravel_index(mask[1].argmax(), (64, 64)) == (12, 10)
    mid = ((start + goal) / 2).astype(int)
    assert mask[2][mid[1], mid[0]] > 0.9 and mask[2][5, 60] == 0


def _zero_denoiser(x_t, condition, t):
    return np.zeros_like(x_t)


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_inpainting_keeps_the_endpoints(sampler):
    schedule = NoiseSchedule.squared_cosine(20)
    known = to_diffusion(np.stack([mask_x0(np.array([32.0, 63.5]), np.array([20.0, 10.0]), np.zeros((2, 2)))]))
    condition = np.zeros((1, 5, 64, 64), np.float32)
    generator = np.random.default_rng(0)
    if sampler == "ddpm":
        out = ddpm_sample(_zero_denoiser, schedule, condition, known, generator)
    else:
        out = ddim_sample(_zero_denoiser, schedule, condition, known, 5, generator)
    assert np.array_equal(out[:, :2], known[:, :2])
    assert np.array_equal(out[:, 2], np.zeros((1, 64, 64)))  # what the denoiser said


def test_ddim_steps_descend_without_repeats():
    assert ddim_steps(100, 4) == [99, 66, 33, 0]
    assert ddim_steps(100, 1) == [99]


def test_path_from_mask_follows_a_drawn_line():
    corner = np.array([50.0, 15.0])
    start, goal = np.array([32.0, 63.5]), np.array([10.0, 10.0])
    drawn = np.stack([start, corner, goal])
    probability = trajectory_mask(drawn)
    path = path_from_mask(probability, start, goal)
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    # Every point lies near the drawn polyline, and the path passes the corner.
    distances = [min(_segment_distance(p, a, b) for a, b in zip(drawn[:-1], drawn[1:])) for p in path]
    assert max(distances) < 1.5
    assert np.min(np.linalg.norm(path - corner, axis=1)) < 2.5
    assert np.max(np.linalg.norm(np.diff(path, axis=0), axis=1)) <= 1.01


def test_gaussian_blob_peaks_at_its_centre():
    blob = gaussian_blob(np.array([5.5, 7.5]))
    assert blob[7, 5] == pytest.approx(1.0)


def _segment_distance(p, a, b):
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0, 1)
    return np.linalg.norm(p - (a + s * ab))


def test_straight_line_weight_penalises_the_straight_answer_on_detours_only():
    from planner.train import mask_loss

    start, corner, goal = np.array([32.0, 63.5]), np.array([50.0, 30.0]), np.array([32.0, 10.0])
    straight = trajectory_mask(np.stack([start, goal]))
    detour_x0 = torch.from_numpy(to_diffusion(mask_x0(start, goal, np.stack([start, corner, goal]))))[None]
    straight_x0 = torch.from_numpy(to_diffusion(mask_x0(start, goal, np.stack([start, goal]))))[None]
    guess = straight_x0  # the model drew the straight line
    line = torch.from_numpy(straight)[None]
    plain = float(mask_loss(guess, detour_x0, 1.0, 0.25))
    weighted = float(mask_loss(guess, detour_x0, 1.0, 0.25, line, 3.0))
    assert weighted > 1.25 * plain
    # On a straight view the straight line is the truth: the weight changes nothing there.
    assert float(mask_loss(guess, straight_x0, 1.0, 0.25, line, 3.0)) == pytest.approx(0.0, abs=1e-9)


def test_timestep_features_are_sinusoids_of_the_scaled_step():
    from planner.schedule import timestep_features

    features = timestep_features(np.array([0, 50]), 8, 100)
    assert features.shape == (2, 8) and features.dtype == np.float32
    assert np.allclose(features[0], [0, 0, 0, 0, 1, 1, 1, 1])
    assert features[1, 0] == pytest.approx(math.sin(500.0), abs=1e-3)
