"""Pose errors: measured minus predicted poses, and their RMS as the thesis reports it (thesis 5.2.2, 7.2).

They compare two sets of tool poses and know nothing of logs or fits, so they sit in the kinematics layer,
below both the measurement pipeline (which filters poses by them) and calibration (which minimises them).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from linkcal.kinematics.transforms import euler_zyx_from_transform

__all__ = ["wrap_angle", "pose_error_components", "translation_error", "rotation_error", "pose_error_rms",
           "position_distance", "rotation_angle", "pose_error_distance_angle_rms"]


def wrap_angle(angle) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


def pose_error_components(measured_tool2world, predicted_tool2world, measured_euler=None) -> np.ndarray:
    """Measured minus predicted pose, ``(N, 6)``: ``[dx, dy, dz, drz, dry, drx]`` (thesis 5.2.2, 7.2).

    Translations in metres; rotations are the differences of the ZYX Euler
    angles (rad) wrapped to (−π, π], as the thesis compares poses.
    ``measured_euler`` are the measured poses' angles when already known
    (a calibration compares the same measurements many times).
    """
    measured = np.asarray(measured_tool2world, dtype=float)
    predicted = np.asarray(predicted_tool2world, dtype=float)
    translation = measured[..., :3, 3] - predicted[..., :3, 3]
    if measured_euler is None:
        measured_euler = euler_zyx_from_transform(measured)
    rotation = wrap_angle(measured_euler - euler_zyx_from_transform(predicted))
    return np.concatenate([translation, rotation], axis=-1)


def translation_error(errors) -> np.ndarray:
    """Size of the translation error of each pose, the vector sum of dx, dy, dz (thesis 5.2.2), m."""
    return np.linalg.norm(np.asarray(errors)[..., :3], axis=-1)


def rotation_error(errors) -> np.ndarray:
    """The three Euler-angle errors combined like the translation (thesis 5.2.2), rad.

    Meaningful for small angles only, as the thesis notes; a large result
    marks a pose to discard.
    """
    return np.linalg.norm(np.asarray(errors)[..., 3:], axis=-1)


def pose_error_rms(errors) -> tuple[float, float]:
    """RMS translation (m) and rotation (rad) error of a set of poses, as the thesis reports them.

    The thesis's RMS pools the three components: sqrt(mean of dx², dy², dz²)
    over poses and components (likewise for the Euler angles), which is the
    RMS of :func:`translation_error` divided by √3. The thesis's own numbers
    require this reading: its initial RMS of 25.76 mm (Table 7.1) is below the
    mean error of 44.3 mm that its 2.5-times-mean cutoff of 110.71 mm implies
    (thesis 5.2.2), which an RMS of the error lengths could not be.
    """
    errors = np.asarray(errors, dtype=float)
    if errors.shape[0] == 0:
        raise ValueError("no poses: the RMS error is undefined")
    return (float(np.sqrt(np.mean(errors[:, :3] ** 2))), float(np.sqrt(np.mean(errors[:, 3:] ** 2))))


def position_distance(measured_tool2world, predicted_tool2world) -> np.ndarray:
    """Euclidean distance between measured and predicted tool positions, ``(N,)``, m.

    Parameters
    ----------
    measured_tool2world, predicted_tool2world : (N, 4, 4) array
        Tool poses in the world frame (m).

    Returns
    -------
    (N,) array
        ``|p_measured − p_predicted|`` per pose, m.
    """
    measured = np.asarray(measured_tool2world, dtype=float)
    predicted = np.asarray(predicted_tool2world, dtype=float)
    return np.linalg.norm(measured[..., :3, 3] - predicted[..., :3, 3], axis=-1)


def rotation_angle(measured_tool2world, predicted_tool2world) -> np.ndarray:
    """Geodesic angle between measured and predicted tool orientations, ``(N,)``, rad in [0, π].

    The angle of the rotation ``R_measured · R_predictedᵀ``: the smallest
    rotation that turns one orientation into the other, free of the
    Euler-angle singularity of :func:`rotation_error`.

    Parameters
    ----------
    measured_tool2world, predicted_tool2world : (N, 4, 4) array
        Tool poses in the world frame.

    Returns
    -------
    (N,) array
        Rotation angle per pose, rad.
    """
    measured = np.asarray(measured_tool2world, dtype=float)
    predicted = np.asarray(predicted_tool2world, dtype=float)
    difference = (Rotation.from_matrix(measured[..., :3, :3].reshape(-1, 3, 3))
                  * Rotation.from_matrix(predicted[..., :3, :3].reshape(-1, 3, 3)).inv())
    return difference.magnitude().reshape(measured.shape[:-2])


def pose_error_distance_angle_rms(measured_tool2world, predicted_tool2world,
                                  orientation: bool = True) -> tuple[float, float | None]:
    """RMS of the position distance (m) and of the geodesic rotation angle (rad) over poses.

    These are the RMS values a user computing Euclidean distances and
    rotation angles expects; :func:`pose_error_rms` gives the thesis's
    per-component RMS instead (its translation value is this distance RMS
    divided by √3).

    Parameters
    ----------
    measured_tool2world, predicted_tool2world : (N, 4, 4) array
        Tool poses in the world frame (m), N ≥ 1.
    orientation : bool
        False for position-only measurements: the angle is then None.

    Returns
    -------
    (float, float or None)
        ``sqrt(mean |Δp|²)`` in m and ``sqrt(mean angle²)`` in rad.
    """
    distance = position_distance(measured_tool2world, predicted_tool2world)
    if distance.size == 0:
        raise ValueError("no poses: the RMS error is undefined")
    distance_rms = float(np.sqrt(np.mean(distance**2)))
    if not orientation:
        return distance_rms, None
    return distance_rms, float(np.sqrt(np.mean(rotation_angle(measured_tool2world, predicted_tool2world) ** 2)))
