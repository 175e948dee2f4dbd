"""The random world generator: valid worlds of every family, the same for the same seed."""
import numpy as np
import pytest

from sim.generate import FAMILIES, random_world
from sim.viewpoints import random_viewpoint
from sim.world import PERSON_RADIUS_M, load_world, save_world
from sim.world_yaml import world_to_data


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_gives_valid_varied_worlds(family, tmp_path):
    worlds = [random_world(seed, family) for seed in range(12)]
    sizes = {w.arena.size_ne_m for w in worlds}
    assert len(sizes) == len(worlds)                       # sizes vary
    assert len({len(w.obstacles) + len(w.occluders) for w in worlds}) > 2   # so do counts
    for world in worlds:
        assert {"hospital", "accident"} <= set(world.sites)
        assert 1 <= len(world.people) <= 4
        grid = world.occupancy_grid(0.1, 0.0)
        for person in world.people:
            # Everyone stands, lies and walks clear of obstacles, whenever one looks.
            for t in (0.0, 7.0, 30.0):
                feet, head = person.body_axis_ne(t)
                body = feet + np.linspace(0.0, 1.0, 9)[:, None] * (head - feet)
                for obstacle in world.obstacles:
                    assert np.all(obstacle.footprint_distance_m(body) >= PERSON_RADIUS_M)
        assert grid.is_free_ne(world.home_ned[None, :2])[0]
        starts = [p.position_ned[:2] for p in world.people]
        assert all(np.linalg.norm(a - b) > 2.0 for i, a in enumerate(starts)
                   for b in starts[i + 1:])
    # What the generator makes survives the trip through a YAML file.
    save_world(worlds[0], tmp_path / "w.yaml")
    assert world_to_data(load_world(tmp_path / "w.yaml"))["obstacles"] == \
        world_to_data(worlds[0])["obstacles"]


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_world(family):
    a = world_to_data(random_world(np.random.default_rng(5), family))
    b = world_to_data(random_world(5, family))
    c = world_to_data(random_world(6, family))
    assert a == b and a != c


def test_family_character():
    yards = [random_world(s, "yard") for s in range(6)]
    assert all(w.environment == "outdoor" and w.floor == "grass" for w in yards)
    assert all(any(o.kind == "vegetation" for o in w.occluders) for w in yards)
    rooms = [random_world(s, "cluttered_room") for s in range(6)]
    opens = [random_world(s, "open_room") for s in range(6)]
    assert np.mean([len(w.obstacles) for w in rooms]) > 2 * np.mean([len(w.obstacles)
                                                                        for w in opens])
    corridors = [random_world(s, "corridor") for s in range(6)]
    assert all(w.environment == "indoor" and len(w.obstacles) >= 6 for w in corridors)
    walkers = sum(p.moves for s in range(20) for p in random_world(s, "open_room").people)
    statics = sum(not p.moves for s in range(20) for p in random_world(s, "open_room").people)
    assert walkers > 3 and statics > 3
    postures = {p.posture for s in range(30) for p in random_world(s, "yard").people}
    assert postures == {"standing", "lying"}


def test_unknown_family():
    with pytest.raises(ValueError, match="unknown world family"):
        random_world(0, "moon")


def test_viewpoints_are_free_and_mostly_see_someone():
    from perception.camera import CameraIntrinsics
    from sim.render import Renderer
    seen = 0
    for seed in range(8):
        rng = np.random.default_rng(seed)
        world = random_world(rng, "open_room")
        pose = random_viewpoint(rng, world, t_s=0.0)
        grid = world.occupancy_grid(0.1, 0.3)
        assert grid.is_free_ne(pose.position_ned[None, :2])[0]
        assert -2.3 < pose.position_ned[2] < -0.9
        frame = Renderer(world, CameraIntrinsics.d455(64, 48), seed=seed).render(pose, 0.0)
        seen += any(p.visible_fraction > 0.3 for p in frame.people)
    assert seen >= 5


@pytest.mark.parametrize("family", FAMILIES)
def test_each_handover_site_names_the_person_nearest_it(family):
    # the mission says "the doctor near the hospital": nobody else stands, or walks, within
    # 1.5 m of as near the hospital as the doctor does
    from sim.generate import handover_world
    for seed in range(6):
        world = handover_world(seed, family)
        for site, role in (("hospital", "doctor"), ("accident", "victim")):
            site_ne = world.sites[site].position_ned[:2]
            own_m = float(np.linalg.norm(world.person(role).position_at(0.0)[:2] - site_ne))
            for person in world.people:
                if person.name == role:
                    continue
                for t_s in np.arange(0.0, 300.0, 1.0):
                    other_m = float(np.linalg.norm(person.position_at(float(t_s))[:2] - site_ne))
                    assert other_m > own_m + 1.4, (family, seed, site, person.name, t_s)
