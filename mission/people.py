"""Everyone the camera has seen, remembered where they stood until the camera says they left.

The transit keeps people at the stand-off; the camera sees only ahead, and someone the vehicle
has turned away from (a victim lying where it flew in) must still be kept clear when it flies
out again. :class:`PeopleMemory` keeps one place per person from the detections of each frame:

- a detection near a remembered place (``FOLLOW_M``: a walker moves between frames) updates it;
  one near none starts a new place, which counts once a second frame confirms it (one stray box
  is not a person);
- a place the frame shows (inside the image, not hidden behind something nearer) with nobody
  detected there is a miss; ``MISSES`` in a row, over ``GONE_S`` at least, and the person has
  gone (a detector that misses one frame in three must not make a person vanish: a count alone
  is met within seconds at the camera's rate);
- a place not seen for ``MEMORY_S`` is forgotten (they have walked off somewhere unseen).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.camera import CameraIntrinsics, CameraPose, world_to_pixel

FOLLOW_M = 0.8
MISSES = 5
GONE_S = 2.0
MEMORY_S = 60.0
# Where a place is looked for in a frame: a standing body's middle and a lying one's, and how
# much nearer than that a depth reading must be to hide it.
LOOK_HEIGHTS_M = (0.2, 1.0)
HIDDEN_MARGIN_M = 0.6
MAX_RANGE_M = 10.0           # farther than this, a frame without a detection says little


@dataclass
class Place:
    ne: np.ndarray
    last_s: float
    hits: int = 1
    misses: int = 0


class PeopleMemory:
    def __init__(self) -> None:
        self.places: list[Place] = []

    def update(self, time_s: float, people_ne: list, depth_m: np.ndarray | None, intrinsics: CameraIntrinsics,
               pose: CameraPose) -> None:
        """Fold in one frame's detections (``people_ne``: where each detected person stands)."""
        matched: set[int] = set()
        for ne in (np.asarray(p, dtype=float) for p in people_ne):
            distances = [np.linalg.norm(place.ne - ne) if i not in matched else np.inf
                         for i, place in enumerate(self.places)]
            nearest = int(np.argmin(np.array(distances, dtype=float))) if distances else -1
            if nearest >= 0 and distances[nearest] < FOLLOW_M:
                place = self.places[nearest]
                place.ne, place.last_s, place.hits, place.misses = ne, time_s, place.hits + 1, 0
                matched.add(nearest)
            else:
                self.places.append(Place(ne, time_s))
                matched.add(len(self.places) - 1)
        for i, place in enumerate(self.places):
            if i not in matched and depth_m is not None and _in_view(place.ne, depth_m, intrinsics, pose):
                place.misses += 1
        self.places = [p for p in self.places
                       if not _gone(p, time_s) and time_s - p.last_s <= MEMORY_S]

    def recent_ne(self, now_s: float, within_s: float, min_hits: int = 2) -> list[np.ndarray]:
        """Where the people detected in the last ``within_s`` stand (their latest detections), each
        seen in ``min_hits`` frames at least."""
        return [p.ne for p in self.places if p.hits >= min_hits and now_s - p.last_s <= within_s]

    def people_ne(self, now_s: float) -> list[np.ndarray]:
        """Where the people remembered now stand (each seen in two frames at least)."""
        return [p.ne for p in self.places if p.hits >= 2 and now_s - p.last_s <= MEMORY_S]


def _gone(place: Place, time_s: float) -> bool:
    return place.misses >= MISSES and time_s - place.last_s >= GONE_S


def _in_view(ne: np.ndarray, depth_m: np.ndarray, intrinsics: CameraIntrinsics, pose: CameraPose) -> bool:
    """Whether the frame shows where someone at ``ne`` would be (in the image, near enough,
    nothing nearer in the way)."""
    rows, cols = depth_m.shape
    scaled = intrinsics.scaled(cols, rows)
    points = np.array([[ne[0], ne[1], -height_m] for height_m in LOOK_HEIGHTS_M])
    uv_px, z_m = world_to_pixel(points, scaled, pose)
    for (u, v), z in zip(uv_px, z_m):
        if not (0.1 < z < MAX_RANGE_M and 0 <= u < cols and 0 <= v < rows):
            continue
        seen_m = float(depth_m[int(v), int(u)])
        if seen_m > 0 and seen_m >= z - HIDDEN_MARGIN_M:
            return True
    return False
