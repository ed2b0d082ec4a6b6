"""Homogeneous transforms, vectorised over leading axes.

Every function takes arrays of any leading shape ``(...)`` and returns
``(..., 4, 4)`` matrices. Frames are named in the pytransform3d style: a
matrix ``base2world`` maps coordinates in the base frame to the world frame,
so ``p_world = base2world @ p_base``.

Angles are radians and lengths metres throughout (SI inside).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "translation",
    "link_transform",
    "pose6_transform",
    "axis_transform",
    "invert_transform",
    "check_transform",
    "euler_zyx_from_transform",
    "transform_from_position_euler_zyx",
    "markers_from_tool2world",
]


def _identity_like(shape: tuple[int, ...]) -> np.ndarray:
    out = np.zeros(shape + (4, 4))
    out[..., 0, 0] = out[..., 1, 1] = out[..., 2, 2] = out[..., 3, 3] = 1.0
    return out


def rot_x(angle) -> np.ndarray:
    """Rot(x, angle) as a homogeneous transform (thesis eq. 3.5)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = _identity_like(angle.shape)
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


def rot_y(angle) -> np.ndarray:
    """Rot(y, angle) as a homogeneous transform (thesis eq. 3.8)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = _identity_like(angle.shape)
    out[..., 0, 0], out[..., 0, 2] = c, s
    out[..., 2, 0], out[..., 2, 2] = -s, c
    return out


def rot_z(angle) -> np.ndarray:
    """Rot(z, angle) as a homogeneous transform (thesis eq. 3.2)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = _identity_like(angle.shape)
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


def translation(x, y, z) -> np.ndarray:
    """Trans(x, y, z) as a homogeneous transform; arguments broadcast."""
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    out = _identity_like(x.shape)
    out[..., 0, 3], out[..., 1, 3], out[..., 2, 3] = x, y, z
    return out


def link_transform(theta, d, a, alpha, beta) -> np.ndarray:
    """Combined DH / modified-DH link transform (thesis eq. 3.10, 3.11).

    ``A = Rot(z, θ) · Trans(z, d) · Trans(x, a) · Rot(x, α) · Rot(y, β)``.
    With ``β = 0`` this is the Denavit-Hartenberg transform (thesis eq. 3.6);
    with ``d = 0`` it is Hayati's modified transform (thesis eq. 3.9).
    Written out in closed form so that N configurations cost one pass.
    """
    theta, d, a, alpha, beta = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (theta, d, a, alpha, beta))
    )
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    out = np.empty(theta.shape + (4, 4))
    # Rows of Rot(z,θ)·Rot(x,α)·Rot(y,β); the translation is Rot(z,θ)·(a, 0, d).
    out[..., 0, 0] = ct * cb - st * sa * sb
    out[..., 0, 1] = -st * ca
    out[..., 0, 2] = ct * sb + st * sa * cb
    out[..., 0, 3] = a * ct
    out[..., 1, 0] = st * cb + ct * sa * sb
    out[..., 1, 1] = ct * ca
    out[..., 1, 2] = st * sb - ct * sa * cb
    out[..., 1, 3] = a * st
    out[..., 2, 0] = -ca * sb
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca * cb
    out[..., 2, 3] = d
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0
    return out


def pose6_transform(x, y, z, rz, ry, rx) -> np.ndarray:
    """``Trans(x, y, z) · Rot(z, rz) · Rot(y, ry) · Rot(x, rx)``.

    The six-parameter world-to-base (and tool) transform of the thesis
    models (thesis 3.4; the order is reconstructed, see
    the book's appendix "Restoring Table 3.1"). The rotation part is intrinsic ZYX Euler
    angles, the same convention as :func:`euler_zyx_from_transform`.
    """
    return translation(x, y, z) @ rot_z(rz) @ rot_y(ry) @ rot_x(rx)


def axis_transform(axis, angle, displacement) -> np.ndarray:
    """``Rot(u, angle) · Trans(displacement · u)`` about the unit axis ``u`` (a URDF joint's motion).

    ``angle`` and ``displacement`` broadcast; returns ``(..., 4, 4)``.
    """
    axis = np.asarray(axis, dtype=float)
    angle, displacement = np.broadcast_arrays(np.asarray(angle, dtype=float),
                                              np.asarray(displacement, dtype=float))
    out = _identity_like(angle.shape)
    rotvec = angle[..., None] * axis
    out[..., :3, :3] = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(angle.shape + (3, 3))
    # Rot(u, θ) leaves u fixed, so the translation along u is the same before or after it
    out[..., :3, 3] = displacement[..., None] * axis
    return out


def invert_transform(a2b: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms ``(..., 4, 4)`` using ``R^T`` (no general inverse)."""
    a2b = np.asarray(a2b, dtype=float)
    rotation_t = np.swapaxes(a2b[..., :3, :3], -1, -2)
    out = _identity_like(a2b.shape[:-2])
    out[..., :3, :3] = rotation_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rotation_t, a2b[..., :3, 3])
    return out


def check_transform(a2b, tolerance: float = 1e-9) -> np.ndarray:
    """Validate rigid homogeneous transforms and return them as float arrays.

    Raises ``ValueError`` when the shape is not ``(..., 4, 4)``, an entry is
    not finite, the last row is not ``(0, 0, 0, 1)``, or the rotation part is
    not orthonormal with determinant +1 within ``tolerance``.
    """
    a2b = np.asarray(a2b, dtype=float)
    if a2b.ndim < 2 or a2b.shape[-2:] != (4, 4):
        raise ValueError(f"expected (..., 4, 4) transforms, got shape {a2b.shape}")
    if not np.all(np.isfinite(a2b)):
        raise ValueError("transform has non-finite entries")
    if np.max(np.abs(a2b[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])), initial=0.0) > tolerance:
        raise ValueError("last row of a homogeneous transform must be (0, 0, 0, 1)")
    rotation = a2b[..., :3, :3]
    gram = np.einsum("...ki,...kj->...ij", rotation, rotation)
    if np.max(np.abs(gram - np.eye(3)), initial=0.0) > tolerance:
        raise ValueError("rotation part is not orthonormal")
    if np.min(np.linalg.det(rotation), initial=1.0) < 0:
        raise ValueError("rotation part is a reflection (determinant -1)")
    return a2b


def euler_zyx_from_transform(a2b: np.ndarray) -> np.ndarray:
    """Intrinsic ZYX Euler angles ``(rz, ry, rx)`` of ``(..., 4, 4)`` transforms.

    ``R = Rot(z, rz) · Rot(y, ry) · Rot(x, rx)``; singular at ``ry = ±π/2``.
    Returns ``(..., 3)`` radians.
    """
    a2b = np.asarray(a2b, dtype=float)
    lead = a2b.shape[:-2]
    rotations = Rotation.from_matrix(a2b[..., :3, :3].reshape(-1, 3, 3))
    return rotations.as_euler("ZYX").reshape(lead + (3,))


def transform_from_position_euler_zyx(position, euler_zyx) -> np.ndarray:
    """Inverse of (position, :func:`euler_zyx_from_transform`): ``(..., 4, 4)``."""
    position = np.asarray(position, dtype=float)
    euler_zyx = np.asarray(euler_zyx, dtype=float)
    return pose6_transform(
        position[..., 0], position[..., 1], position[..., 2],
        euler_zyx[..., 0], euler_zyx[..., 1], euler_zyx[..., 2],
    )


def markers_from_tool2world(tool2world, markers_tool) -> np.ndarray:
    """World positions ``(N, M, 3)`` of points fixed in the tool (its markers) at poses ``(N, 4, 4)``.

    Lives here rather than with the tracker so that a chain can place its markers without the
    measurement layer (:meth:`linkcal.kinematics.chain.Chain.marker_positions`).
    """
    tool2world = np.asarray(tool2world, dtype=float)
    markers_tool = np.asarray(markers_tool, dtype=float)
    return np.einsum("nij,mj->nmi", tool2world[..., :3, :3], markers_tool) + tool2world[:, None, :3, 3]
