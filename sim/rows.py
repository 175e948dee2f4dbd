"""Arithmetic on batches of 3-vectors stored as 3×K arrays (one row per axis).

A frame shades hundreds of thousands of points; with each axis in its own contiguous row,
every step is a plain vectorised operation, where K×3 rows would make NumPy walk strided
columns and reduce along rows of three.
"""
from __future__ import annotations

import numpy as np


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot product of two 3×K arrays (``b`` may be a 3-vector)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def apply3(matrix: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``matrix @ a`` for a 3×3 matrix and a 3×K array, written out: for such thin products
    this beats a BLAS call (whose threads only contend on a loaded machine)."""
    x, y, z = a[0], a[1], a[2]
    return np.stack([matrix[r, 0] * x + matrix[r, 1] * y + matrix[r, 2] * z for r in range(3)])


def normalise3(a: np.ndarray) -> np.ndarray:
    """Each column scaled to unit length (zero columns stay zero)."""
    return a / np.maximum(np.sqrt(dot3(a, a)), 1e-9)


def middle_of_three(a: np.ndarray) -> np.ndarray:
    """The median of each column's three values."""
    x, y, z = a[0], a[1], a[2]
    return np.maximum(np.minimum(x, y), np.minimum(np.maximum(x, y), z))
