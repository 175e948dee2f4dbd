"""The simulated world: what other packages import.

A world is a YAML file (format: ``missions/worlds/README.md``) holding the arena, the vehicle's
home, named sites, obstacles, occluders and people. The data model lives in
:mod:`sim.world_model`, the YAML reader and writer in :mod:`sim.world_yaml` and the planning
grid in :mod:`sim.occupancy`; this module gathers their public names.
"""
from sim.occupancy import OccupancyGrid
from sim.world_model import (PERSON_RADIUS_M, Arena, BoxObstacle, CylinderObstacle, Obstacle,
                             Occluder, Person, PersonState, Site, World)
from sim.world_yaml import load_world, parse_world, save_world, world_to_data

__all__ = ["Arena", "BoxObstacle", "CylinderObstacle", "Obstacle", "Occluder", "OccupancyGrid",
           "PERSON_RADIUS_M", "Person", "PersonState", "Site", "World", "load_world",
           "parse_world", "save_world", "world_to_data"]
