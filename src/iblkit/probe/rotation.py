"""One rotation type for every frame change a user writes (environment, objects, sun, lights).

A rotation is given as

* a number: a yaw in degrees about +Y,
* ``[yaw, pitch, roll]`` in degrees: R = R_Y(yaw) · R_X(pitch) · R_Z(roll),
* a 3×3 proper rotation matrix (or its 9 numbers row by row), used as it is.

Right-hand rule throughout: a positive yaw swings the front −Z towards −X
(counter-clockwise seen from above), a positive pitch tilts −Z up towards +Y,
a positive roll turns +X towards +Y. The angles are intrinsic: roll first,
then pitch, then yaw. ``docs/conventions.md`` states this once for all stages.
"""
from __future__ import annotations

import numpy as np

from iblkit.errors import IblkitError


def rotation_matrix(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """R = R_Y(yaw) · R_X(pitch) · R_Z(roll), angles in degrees, right-hand rule, (3, 3).

    A rotation R moves the environment: the radiance seen in direction d before
    is seen in direction R d after.
    """
    y, p, r = np.radians([yaw, pitch, roll])
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return ry @ rx @ rz


def as_rotation(rotation) -> np.ndarray:
    """None, a yaw, (yaw, pitch, roll) in degrees or a 3×3 rotation → 3×3 matrix; IblkitError otherwise.

    Text is accepted too ("30", "30,10,0" or nine comma-separated numbers), for flags.
    """
    if rotation is None:
        return np.eye(3)
    if isinstance(rotation, str):
        try:
            rotation = [float(x) for x in rotation.replace(" ", "").split(",") if x]
        except ValueError:
            raise IblkitError(f"cannot parse rotation {rotation!r}",
                              hint="a yaw in degrees about +Y, yaw,pitch,roll, or 9 matrix entries") from None
    if isinstance(rotation, bool):
        raise IblkitError(f"rotation must be numbers, got {rotation!r}")
    try:
        r = np.asarray(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        raise IblkitError(f"rotation must be numbers, got {rotation!r}") from None
    if r.shape in ((), (1,)):
        r = r.reshape(())
        if not np.isfinite(r):
            raise IblkitError(f"yaw must be finite, got {float(r)}")
        return rotation_matrix(float(r))
    if r.shape == (3,):
        if not np.all(np.isfinite(r)):
            raise IblkitError(f"yaw, pitch, roll must be finite, got {r.tolist()}")
        return rotation_matrix(*r)
    if r.shape == (9,):
        r = r.reshape(3, 3)
    if r.shape != (3, 3):
        raise IblkitError(f"rotation must be a yaw, (yaw, pitch, roll) or a 3×3 matrix, got shape {r.shape}")
    if not np.all(np.isfinite(r)) or not np.allclose(r @ r.T, np.eye(3), atol=1e-4) \
            or abs(np.linalg.det(r) - 1.0) > 1e-4:
        raise IblkitError("rotation matrix is not a proper rotation (orthonormal, determinant +1)",
                          hint="give 9 numbers of an orthonormal matrix, row by row, or use yaw,pitch,roll")
    return r
