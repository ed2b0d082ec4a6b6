"""Optical tracker tools: poses from marker positions, the fit indicator, and line fits.

An optical tracker such as the Polaris measures the positions of passive
markers; a *tool* is three or more markers at known positions in the tool's
own frame (thesis 5.1.2). The tool's pose follows from the measured marker
positions, either by a series of cross products through three markers or by a
least-squares rigid fit through all of them (thesis 5.1.3). The tracker
reports, with every pose, the RMS distance between the measured markers and
the fitted tool's markers: the per-frame indicator the thesis filters on
(thesis 5.2.2).

Arrays are vectorised over frames: marker positions are ``(N, n_markers, 3)``
in metres, tool geometry ``(n_markers, 3)`` in metres, poses ``(N, 4, 4)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from linkcal.kinematics.transforms import markers_from_tool2world

__all__ = ["END_EFFECTOR_TOOL", "REFERENCE_TOOL", "REFERENCE_MARKERS", "check_markers",
           "tool2world_from_markers_cross", "tool2world_from_markers_lstsq", "tool2world_from_markers",
           "fit_rms", "markers_from_tool2world", "quaternion_from_tool2world",
           "tool2world_from_quaternion", "tool_distances", "fit_line", "distance_to_line", "static_position_rms"]

#: tool names in the tracker logs: the end-effector's tool and the F200i reference tool
END_EFFECTOR_TOOL = "end_effector"
REFERENCE_TOOL = "f200i"
#: markers D, E, F of the F200i reference tool in its own frame, metres (thesis 5.1.2)
REFERENCE_MARKERS = {"D": np.array([60.255, 104.691, 0.0]) * 1e-3,
                     "E": np.zeros(3),
                     "F": np.array([87.893, 0.0, 0.0]) * 1e-3}

FIT_METHODS = ("cross", "lstsq")


def check_markers(markers_world, markers_tool) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``(N, M, 3)`` measured and ``(M, 3)`` tool-frame markers; return float arrays."""
    markers_world = np.asarray(markers_world, dtype=float)
    markers_tool = np.asarray(markers_tool, dtype=float)
    if markers_world.ndim == 2:
        markers_world = markers_world[None]
    if markers_tool.ndim != 2 or markers_tool.shape[1] != 3 or markers_tool.shape[0] < 3:
        raise ValueError(f"tool geometry must be (M >= 3, 3), got {markers_tool.shape}")
    if markers_world.ndim != 3 or markers_world.shape[1:] != markers_tool.shape:
        raise ValueError(f"measured markers must be (N, {markers_tool.shape[0]}, 3), "
                         f"got {markers_world.shape}")
    if not (np.all(np.isfinite(markers_world)) and np.all(np.isfinite(markers_tool))):
        raise ValueError("marker positions must be finite")
    return markers_world, markers_tool


def _triad(points: np.ndarray) -> np.ndarray:
    """Orthonormal axes (as matrix columns) through the first three points of ``(..., M, 3)``."""
    u = points[..., 1, :] - points[..., 0, :]
    v = points[..., 2, :] - points[..., 0, :]
    e1 = u / np.linalg.norm(u, axis=-1, keepdims=True)
    normal = np.cross(u, v)
    e3 = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    e2 = np.cross(e3, e1)
    return np.stack([e1, e2, e3], axis=-1)


def _assemble(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def tool2world_from_markers_cross(markers_world, markers_tool) -> np.ndarray:
    """Tool pose from three markers by cross products (thesis 5.1.3, the direct method).

    The first marker is the origin of a triad, the direction to the second is
    its first axis and the normal of the three markers' plane its third, built
    alike from the tool geometry and from the measurement; the rotation maps one
    triad onto the other. Exact for noise-free markers; noise on the first two
    markers enters the orientation unaveraged. Only the first three markers
    are used.
    """
    markers_world, markers_tool = check_markers(markers_world, markers_tool)
    rotation = _triad(markers_world) @ _triad(markers_tool).T
    translation = markers_world[:, 0] - rotation @ markers_tool[0]
    return _assemble(rotation, translation)


def tool2world_from_markers_lstsq(markers_world, markers_tool) -> np.ndarray:
    """Tool pose minimising the sum of squared marker distances (Kabsch, thesis 5.1.3).

    The least-squares alternative the thesis mentions: centroids remove the
    translation, the SVD of the cross-covariance gives the rotation, and a sign
    correction keeps it proper (no reflection).
    """
    markers_world, markers_tool = check_markers(markers_world, markers_tool)
    centre_tool = markers_tool.mean(axis=0)
    centre_world = markers_world.mean(axis=1)
    covariance = np.einsum("mi,nmj->nij", markers_tool - centre_tool, markers_world - centre_world[:, None])
    u, _, vt = np.linalg.svd(covariance)
    sign = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    correction = np.ones(u.shape[:-1])
    correction[:, -1] = sign
    rotation = np.swapaxes(vt, -1, -2) @ (correction[..., None] * np.swapaxes(u, -1, -2))
    translation = centre_world - rotation @ centre_tool
    return _assemble(rotation, translation)


def tool2world_from_markers(markers_world, markers_tool, method: str = "lstsq") -> np.ndarray:
    """Tool pose by ``method``: ``"cross"`` (cross products) or ``"lstsq"`` (least squares)."""
    if method == "cross":
        return tool2world_from_markers_cross(markers_world, markers_tool)
    if method == "lstsq":
        return tool2world_from_markers_lstsq(markers_world, markers_tool)
    raise ValueError(f"unknown tool-fit method {method!r}; use one of {FIT_METHODS}")


def fit_rms(markers_world, markers_tool, tool2world) -> np.ndarray:
    """The tracker's per-frame indicator: RMS marker distance after the fit, ``(N,)`` metres.

    It measures how well the measured markers fit the rigid tool geometry
    (thesis 5.1.3, 5.2.2): zero for a perfect rigid fit, larger when one
    marker is displaced by occlusion, a reflection or noise.
    """
    markers_world, markers_tool = check_markers(markers_world, markers_tool)
    fitted = markers_from_tool2world(tool2world, markers_tool)
    return np.sqrt(np.mean(np.sum((fitted - markers_world) ** 2, axis=-1), axis=-1))


def quaternion_from_tool2world(tool2world) -> np.ndarray:
    """Unit quaternions ``(N, 4)`` as ``(qw, qx, qy, qz)`` with ``qw >= 0`` (tracker convention)."""
    tool2world = np.asarray(tool2world, dtype=float)
    quaternion = Rotation.from_matrix(tool2world[..., :3, :3].reshape(-1, 3, 3)).as_quat(scalar_first=True)
    quaternion *= np.where(quaternion[:, :1] < 0, -1.0, 1.0)  # q and -q are the same rotation
    return quaternion.reshape(tool2world.shape[:-2] + (4,))


def tool2world_from_quaternion(quaternion, translation) -> np.ndarray:
    """Poses ``(N, 4, 4)`` from ``(qw, qx, qy, qz)`` quaternions and translations (metres)."""
    quaternion = np.asarray(quaternion, dtype=float)
    translation = np.asarray(translation, dtype=float)
    rotation = Rotation.from_quat(quaternion.reshape(-1, 4), scalar_first=True).as_matrix()
    return _assemble(rotation.reshape(quaternion.shape[:-1] + (3, 3)), translation)


def tool_distances(markers_tool) -> np.ndarray:
    """Distances between the tool's markers, pairs (0, 1), (0, 2), ..., (1, 2), ... in metres.

    The tracker identifies a tool by these distances, so they must be large
    and differ from each other (thesis 5.1.2).
    """
    markers_tool = np.asarray(markers_tool, dtype=float)
    first, second = np.triu_indices(len(markers_tool), k=1)
    return np.linalg.norm(markers_tool[second] - markers_tool[first], axis=-1)


def fit_line(points) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares straight line through ``(N, 3)`` points: ``(centroid, unit direction)``.

    The direction is the principal axis of the points (first right singular
    vector), which minimises the sum of squared distances to the line
    (thesis 5.1.3, straight-line trajectories).
    """
    points = np.asarray(points, dtype=float)
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, vt[0]


def distance_to_line(points, centroid, direction) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to a line, and its position along it scaled to [0, 1].

    Returns ``(distance (N,), position (N,))``; the position is the projection
    onto the line, 0 at the first extreme and 1 at the last (the abscissa of
    thesis figures 5.3-5.5).
    """
    relative = np.asarray(points, dtype=float) - centroid
    along = relative @ direction
    distance = np.linalg.norm(relative - along[:, None] * direction, axis=-1)
    span = along.max() - along.min()
    position = (along - along.min()) / span if span > 0 else np.zeros_like(along)
    return distance, position


def static_position_rms(positions) -> float:
    """RMS distance of repeated positions ``(N, 3)`` from their mean (thesis 5.1.3, static test)."""
    positions = np.asarray(positions, dtype=float)
    return float(np.sqrt(np.mean(np.sum((positions - positions.mean(axis=0)) ** 2, axis=-1))))
