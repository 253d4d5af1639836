"""The floor of a single camera from the people walking on it (no markers).

An upright person of height ``H`` whose feet are at the image point ``f`` has the head at the
projection of ``F - H n``, where ``F`` is the floor point on the ray through ``f`` (the plane
``n · X = d``). Given many people's feet and heads (boxes of a tracker or of an annotation,
``frame, id, x, y, w, h`` as MOTChallenge writes them) and a mean height, the floor's pitch,
roll and the camera height follow by robust least squares on the heads' image positions, each
residual relative to the person's image height (people's heights vary by about 7 %, the same
share near and far). This is the self-calibration of a camera from walking people
(Lv, Zhao and Nevatia, "Self-calibration of a camera from video of a walking human", ICPR
2002) reduced to the floor: the intrinsics come from the camera file.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from frogcli.errors import DataError
from frogcli.geometry.ground import GroundCamera, GroundPlane, plane_from_normal

#: Starts of the fit: pitch (deg) x camera height (m); the best local optimum wins.
_PITCH_STARTS_DEG = (-5.0, 10.0, 25.0, 45.0, 65.0)
_HEIGHT_STARTS_M = (1.0, 2.5, 6.0, 15.0)


def normal_from_angles(pitch: float, roll: float) -> np.ndarray:
    """Unit floor normal of a camera with ``pitch`` and ``roll`` (rad), as
    :attr:`GroundPlane.pitch` and :attr:`GroundPlane.roll` define them."""
    c = np.cos(pitch)
    return np.array([-np.sin(roll) * c, np.cos(roll) * c, np.sin(pitch)])


def head_points(feet: np.ndarray, normal: np.ndarray, d: float, height_m: float,
                camera: GroundCamera) -> np.ndarray:
    """Image points ``(N, 2)`` (px) of the heads of people ``height_m`` tall with their feet at
    image points ``feet`` ``(N, 2)`` on the floor ``normal · X = d``; NaN above the horizon."""
    rays = np.column_stack([(feet[:, 0] - camera.cx) / camera.focal_px,
                            (feet[:, 1] - camera.cy) / camera.focal_px,
                            np.ones(len(feet))])
    denom = rays @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(denom > 1e-9, d / denom, np.nan)
        head = rays * scale[:, None] - height_m * normal
        return np.column_stack([camera.focal_px * head[:, 0] / head[:, 2] + camera.cx,
                                camera.focal_px * head[:, 1] / head[:, 2] + camera.cy])


def ground_from_people(feet: np.ndarray, heads: np.ndarray, camera: GroundCamera,
                       height_m: float = 1.7, loss_scale: float = 0.05) -> GroundPlane:
    """Floor plane from the feet and heads of upright people of mean height ``height_m``.

    Parameters
    ----------
    feet, heads : (N, 2) float
        Image points (px, in ``camera``'s pinhole image) of each person's feet (the box's
        bottom centre) and head (its top centre); N >= 10 people, ideally at several depths.
    camera : GroundCamera
    height_m : float
        Mean height of the people (m); the camera height scales with it.
    loss_scale : float
        Soft-L1 scale of the residuals, relative to each person's image height: boxes cut by
        occlusion or the image border weigh less than that.

    Returns
    -------
    GroundPlane
        ``source`` ``people``; ``stats``: ``people``, ``median_rel_error`` (head row error over
        box height), ``rows_spanned_px`` (how far apart the feet are in rows: small spans give
        a poorly fixed pitch).

    Raises
    ------
    DataError
        Too few people, degenerate boxes, or no plane that puts their heads above their feet.
    """
    feet = np.asarray(feet, np.float64).reshape(-1, 2)
    heads = np.asarray(heads, np.float64).reshape(-1, 2)
    size = feet[:, 1] - heads[:, 1]
    keep = np.all(np.isfinite(feet), axis=1) & np.all(np.isfinite(heads), axis=1) & (size > 2)
    feet, heads, size = feet[keep], heads[keep], size[keep]
    if len(feet) < 10:
        raise DataError(f"need at least 10 people's boxes (feet below heads) to find the floor, "
                        f"got {len(feet)}: give more frames or tracks")

    def residuals(p: np.ndarray) -> np.ndarray:
        normal = normal_from_angles(p[0], p[1])
        pred = head_points(feet, normal, float(np.exp(p[2])), height_m, camera)
        res = (pred - heads) / size[:, None]
        return np.where(np.isfinite(res), res, 10.0).ravel()

    best = None
    for pitch in _PITCH_STARTS_DEG:
        for d in _HEIGHT_STARTS_M:
            fit = least_squares(residuals, [np.radians(pitch), 0.0, np.log(d)],
                                loss="soft_l1", f_scale=loss_scale, x_scale=[0.1, 0.05, 0.5])
            if best is None or fit.cost < best.cost:
                best = fit
    normal = normal_from_angles(best.x[0], best.x[1])
    d = float(np.exp(best.x[2]))
    pred = head_points(feet, normal, d, height_m, camera)
    rel = np.abs(pred[:, 1] - heads[:, 1]) / size
    if not np.all(np.isfinite(pred)) or np.median(rel) > 0.5:
        raise DataError("no floor puts these people's heads above their feet: check that "
                        "the boxes are whole upright people in this camera's image")
    plane = plane_from_normal(normal, d, camera, "people")
    stats = {"people": len(feet), "height_m": float(height_m),
             "median_rel_error": float(np.median(rel)),
             "rows_spanned_px": float(np.ptp(feet[:, 1]))}
    return GroundPlane(plane.normal, plane.d, camera, "people", stats)
