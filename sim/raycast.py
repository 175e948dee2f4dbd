"""Vectorised ray intersections with the renderer's primitive shapes.

Rays are ``origin + t * direction`` with one origin (the camera) and a direction per pixel, given
as three arrays of one shape (``dx, dy, dz``). The renderer scales directions so their
camera-frame z is 1, which makes ``t`` the z-depth. Each shape is intersected in its own local
frame; a linear map of both origin and directions leaves ``t`` unchanged, so a scaled frame
turns a unit sphere into an ellipsoid for free.

``intersect_*`` return the distance ``t`` per ray (``inf`` where the ray misses or the hit is
behind the origin); only the first intersection in front of the origin counts, as the camera is
never inside a shape. ``normal_*`` give the outward local normal (not normalised) at local
surface points (3×K arrays, one row per axis), so the renderer can shade the few pixels a shape wins without keeping normals
for every ray it tried.
"""
from __future__ import annotations

import numpy as np

_EPS_T = 1e-4


def intersect_box(o: np.ndarray, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray,
                  half: np.ndarray) -> np.ndarray:
    """An axis-aligned box centred at the local origin with half extents ``half`` (3)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_near = np.full(dx.shape, -np.inf, dtype=dx.dtype)
        t_far = np.full(dx.shape, np.inf, dtype=dx.dtype)
        for axis, d in enumerate((dx, dy, dz)):
            inv = 1.0 / d
            t1 = (-half[axis] - o[axis]) * inv
            t2 = (half[axis] - o[axis]) * inv
            np.maximum(t_near, np.minimum(t1, t2), out=t_near)
            np.minimum(t_far, np.maximum(t1, t2), out=t_far)
    # NaN appears only for a ray parallel to a face lying exactly in its plane: a miss.
    return np.where((t_near <= t_far) & (t_near > _EPS_T), t_near, np.inf)


def normal_box(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Normals at surface points ``p`` (3×K) of the box: the face the point lies closest to."""
    cx, cy, cz = (np.abs(p[axis]) / half[axis] for axis in range(3))
    on_x = (cx >= cy) & (cx >= cz)
    on_y = ~on_x & (cy >= cz)
    on_z = ~on_x & ~on_y
    return np.stack([np.where(on_x, np.sign(p[0]), 0.0), np.where(on_y, np.sign(p[1]), 0.0),
                     np.where(on_z, np.sign(p[2]), 0.0)]).astype(p.dtype)


def intersect_cylinder(o: np.ndarray, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray,
                       radius: float, half_height: float) -> np.ndarray:
    """A capped cylinder about the local z axis, ``z`` in ``[-half_height, half_height]``."""
    a = dx * dx + dy * dy
    b = 2.0 * (o[0] * dx + o[1] * dy)
    c = o[0] * o[0] + o[1] * o[1] - radius * radius
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2.0 * a)
        z_side = o[2] + t_side * dz
        side_ok = (disc >= 0.0) & (t_side > _EPS_T) & (np.abs(z_side) <= half_height)
        # Caps: the ray enters through the cap facing it.
        cap_z = np.where(dz < 0.0, half_height, -half_height)
        t_cap = (cap_z - o[2]) / dz
        x_cap, y_cap = o[0] + t_cap * dx, o[1] + t_cap * dy
        cap_ok = (t_cap > _EPS_T) & (x_cap * x_cap + y_cap * y_cap <= radius * radius)
    return np.minimum(np.where(side_ok, t_side, np.inf), np.where(cap_ok, t_cap, np.inf))


def normal_cylinder(p: np.ndarray, radius: float, half_height: float) -> np.ndarray:
    on_cap = (half_height - np.abs(p[2])) < (radius - np.hypot(p[0], p[1]))
    side = ~on_cap
    return np.stack([p[0] * side, p[1] * side, np.where(on_cap, np.sign(p[2]), 0.0)]
                    ).astype(p.dtype)


def intersect_sphere(o: np.ndarray, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray,
                     radius: float = 1.0) -> np.ndarray:
    """A sphere centred at the local origin (an ellipsoid when the local frame is scaled)."""
    a = dx * dx + dy * dy + dz * dz
    b = 2.0 * (o[0] * dx + o[1] * dy + o[2] * dz)
    c = float(o @ o) - radius * radius
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2.0 * a)
    return np.where((disc >= 0.0) & (t > _EPS_T), t, np.inf)


def normal_sphere(p: np.ndarray) -> np.ndarray:
    return p


def intersect_capsule(o: np.ndarray, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray,
                      a_end: np.ndarray, b_end: np.ndarray, radius: float) -> np.ndarray:
    """A capsule: the points within ``radius`` of the segment ``a_end``–``b_end``."""
    axis = b_end - a_end
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return intersect_sphere(o - a_end, dx, dy, dz, radius)
    u = axis / length
    w = o - a_end
    du = u[0] * dx + u[1] * dy + u[2] * dz
    dd = dx * dx + dy * dy + dz * dz
    wu = float(w @ u)
    dw = w[0] * dx + w[1] * dy + w[2] * dz
    qa = dd - du * du
    qb = 2.0 * (dw - du * wu)
    qc = float(w @ w) - wu * wu - radius * radius
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        t_body = (-qb - np.sqrt(disc)) / (2.0 * qa)
        s = wu + t_body * du  # where along the axis the ray meets the infinite cylinder
    body_ok = (disc >= 0.0) & (s >= 0.0) & (s <= length)
    # Past either end of the straight part the first hit is on that end's sphere.
    end = (s > length).astype(dx.dtype)
    ex = end * axis[0] - w[0]
    ey = end * axis[1] - w[1]
    ez = end * axis[2] - w[2]  # from the ray origin to that sphere's centre
    eb = -2.0 * (ex * dx + ey * dy + ez * dz)
    ec = ex * ex + ey * ey + ez * ez - radius * radius
    e_disc = eb * eb - 4.0 * dd * ec
    with np.errstate(invalid="ignore"):
        t_end = (-eb - np.sqrt(e_disc)) / (2.0 * dd)
    t = np.where(body_ok, t_body, np.where(e_disc >= 0.0, t_end, np.inf))
    return np.where(t > _EPS_T, t, np.inf)


def normal_capsule(p: np.ndarray, a_end: np.ndarray, b_end: np.ndarray) -> np.ndarray:
    a_end = np.asarray(a_end, dtype=p.dtype)[:, None]
    axis = np.asarray(b_end, dtype=p.dtype)[:, None] - a_end
    length_sq = float((axis * axis).sum())
    if length_sq < 1e-18:
        return p - a_end
    rel = p - a_end
    along = np.clip((rel[0] * axis[0] + rel[1] * axis[1] + rel[2] * axis[2]) / length_sq,
                    0.0, 1.0)
    return rel - along * axis
