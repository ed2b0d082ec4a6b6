"""The planar four-bar closure that drives the dependent joint J3 (thesis 3.3).

Geometry (reconstructed: the book's appendix "Restoring Table 3.1"), in the plane of the
crank frame: ground pivot O2 at the origin (joint J2), ground pivot O4 at
distance ``ground`` (L1) in direction ``ground_angle`` (γ); crank O2→A of
length ``crank`` (L2 = a2) at angle φ = θ2 + δ2; coupler A→B of length
``coupler`` (L3); follower O4→B of length ``follower`` (L4). With ψ the
direction of A→B, the dependent joint angle is ``θ3 = ψ − γ − φ``.

At parallelogram lengths (L1 = L3, L2 = L4) on the ``open`` branch this
reduces to ``θ3 = −φ`` (thesis eq. 3.12): the coupler keeps the orientation
of the ground link.

A branch is a continuous assembly only between folded configurations, where
coupler and follower line up (transmission angle 0° or 180°) and the two
assemblies meet: a parallelogram folds when the crank lines up with the
ground link (φ = γ or γ − 180°) and past that point may continue as either
assembly. The branch is therefore fixed at a *reference* crank angle (0 by
default, the crank's zero direction) and a configuration is refused
(:class:`~linkcal.errors.FourBarAssemblyError` naming it) when the crank,
turning from the reference to it, passes a configuration whose transmission
angle comes within :data:`MIN_TRANSMISSION_ANGLE` of a fold, or one that
cannot be assembled; no configuration silently jumps to the other assembly.
"""

from __future__ import annotations

import numpy as np

from linkcal.errors import FourBarAssemblyError

__all__ = ["BRANCHES", "parallelogram_angle", "fourbar_points", "fourbar_angle", "fourbar_angle_partials",
           "check_fourbar"]

#: ``open``: the quadrilateral O2-A-B-O4 does not cross itself (contains the
#: parallelogram); ``crossed``: the other circle intersection (anti-parallelogram).
BRANCHES = {"open": -1.0, "crossed": +1.0}
#: how close to a fold (transmission angle 0° or 180°) the crank may come between reference and configuration
MIN_TRANSMISSION_ANGLE = np.radians(1.0)


def parallelogram_angle(crank_angle):
    """θ3 of an ideal parallelogram: ``−φ`` (thesis eq. 3.12, sign reconstructed)."""
    return -np.asarray(crank_angle, dtype=float)


def _wrap(angle):
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _largest_transmission_cosine(phi, reference, ground, crank, coupler, follower, ground_angle):
    """Largest |cos μ| (μ the transmission angle) as the crank turns from ``reference`` to ``phi``.

    The distance r from A to O4 fixes μ (law of cosines:
    ``r² = L3² + L4² − 2 L3 L4 cos μ``) and depends on the crank only through
    ``cos(φ − γ)``, so the extremes of r, hence of cos μ, over the turn lie at
    its ends or where it passes a multiple of 180°. Values above 1 mean the
    four-bar cannot be assembled somewhere on the way.
    """
    start = np.minimum(reference, phi) - ground_angle
    end = np.maximum(reference, phi) - ground_angle
    cos_high = np.maximum(np.cos(start), np.cos(end))
    cos_low = np.minimum(np.cos(start), np.cos(end))
    two_pi = 2.0 * np.pi
    cos_high = np.where(np.floor(end / two_pi) * two_pi >= start, 1.0, cos_high)
    cos_low = np.where(np.floor((end - np.pi) / two_pi) * two_pi + np.pi >= start, -1.0, cos_low)

    def transmission_cosine(cos_crank):
        r_sq = ground**2 + crank**2 - 2.0 * ground * crank * cos_crank
        return (coupler**2 + follower**2 - r_sq) / (2.0 * coupler * follower)

    return np.maximum(np.abs(transmission_cosine(cos_high)), np.abs(transmission_cosine(cos_low)))


def fourbar_points(crank_angle, ground, crank, coupler, follower, ground_angle=np.pi / 2,
                   branch: str = "open", reference=0.0):
    """Joint positions ``O2, A, B, O4``, each ``(N, 2)``, of a planar four-bar.

    B is the intersection of the circle of radius ``coupler`` about A with
    the circle of radius ``follower`` about O4, on the chosen ``branch`` at
    the ``reference`` crank angle (rad; ``open`` contains the parallelogram
    there). Raises :class:`FourBarAssemblyError` naming the configurations
    that cannot be assembled (the two circles do not meet) or that the crank
    reaches from the reference only through a fold (module docstring); never
    returns NaN.
    """
    if branch not in BRANCHES:
        raise ValueError(f"unknown four-bar branch {branch!r}; use one of {sorted(BRANCHES)}")
    phi = np.atleast_1d(np.asarray(crank_angle, dtype=float))
    ground, crank, coupler, follower, ground_angle = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (ground, crank, coupler, follower, ground_angle))
    )
    if np.any(np.array([ground, crank, coupler, follower]) <= 0):
        raise FourBarAssemblyError("four-bar link lengths must be positive")
    o2 = np.zeros(phi.shape + (2,))
    o4 = np.stack(np.broadcast_arrays(ground * np.cos(ground_angle), ground * np.sin(ground_angle)), -1)
    o4 = np.broadcast_to(o4, phi.shape + (2,))
    a = np.stack([crank * np.cos(phi), crank * np.sin(phi)], axis=-1)
    a_to_o4 = o4 - a
    r = np.hypot(a_to_o4[..., 0], a_to_o4[..., 1])
    # Distance along A→O4 of the chord through both circle intersections.
    with np.errstate(divide="ignore", invalid="ignore"):
        along = (r**2 + coupler**2 - follower**2) / (2.0 * r)
        height_sq = coupler**2 - along**2
    bad = ~(r > 0) | ~(height_sq >= 0)
    reference = np.asarray(reference, dtype=float)
    worst = _largest_transmission_cosine(phi, reference, ground, crank, coupler, follower, ground_angle)
    folded = np.broadcast_to(~(worst <= np.cos(MIN_TRANSMISSION_ANGLE)), phi.shape)
    if np.any(bad | folded):
        idx = np.flatnonzero(bad | folded)
        first = f"first at index {idx[0]} (crank angle {np.degrees(phi.flat[idx[0]]):.3f} deg)"
        if bad.flat[idx[0]]:
            message = (f"four-bar cannot be assembled for {idx.size} configuration(s), {first}: the coupler and "
                       "follower circles do not meet")
        else:
            start = np.degrees(np.broadcast_to(reference, phi.shape).flat[idx[0]])
            message = (f"four-bar passes a folded configuration for {idx.size} configuration(s), {first}: "
                       f"turning from the reference crank angle {start:.3f} deg, coupler and follower line up "
                       f"(transmission angle within {np.degrees(MIN_TRANSMISSION_ANGLE):g} deg of 0 or 180 deg) "
                       "or cannot be assembled, and past that point the assembly is ambiguous")
        raise FourBarAssemblyError(message, indices=idx)
    # Which side of A→O4 the branch's B lies on flips with the side of the ground line the crank is on.
    side = np.where(np.sin(ground_angle - reference) < 0, -1.0, 1.0)
    unit = a_to_o4 / r[..., None]
    normal = np.stack([-unit[..., 1], unit[..., 0]], axis=-1)
    b = a + along[..., None] * unit + (BRANCHES[branch] * side * np.sqrt(height_sq))[..., None] * normal
    return o2, a, b, o4


def fourbar_angle(crank_angle, ground, crank, coupler, follower, ground_angle=np.pi / 2,
                  branch: str = "open", reference=0.0):
    """θ3 of a general planar four-bar (thesis 3.3.2); same shape as ``crank_angle``.

    ``reference`` is the crank angle at which ``branch`` is chosen (see
    :func:`fourbar_points`).
    """
    phi = np.asarray(crank_angle, dtype=float)
    _, a, b, _ = fourbar_points(phi, ground, crank, coupler, follower, ground_angle, branch, reference)
    psi = np.arctan2(b[..., 1] - a[..., 1], b[..., 0] - a[..., 0])
    theta = _wrap(psi - ground_angle) - np.atleast_1d(phi)
    return theta.reshape(phi.shape)


def fourbar_angle_partials(crank_angle, ground, crank, coupler, follower, ground_angle=np.pi / 2,
                           branch: str = "open", reference=0.0) -> dict[str, np.ndarray]:
    """Exact partial derivatives of θ3 (thesis 3.3.2) by implicit differentiation.

    The closure ``g = |A(φ, L2) + L3 e(ψ) − O4(L1)|² − L4² = 0`` fixes the
    coupler direction ψ, so ``dψ/dx = −(∂g/∂x) / (∂g/∂ψ)`` for every input x;
    θ3 = ψ − γ − φ adds −1 to the crank-angle partial. Keys: ``crank_angle``,
    ``ground``, ``crank``, ``coupler``, ``follower``; each has the shape of
    ``crank_angle``. Raises :class:`FourBarAssemblyError` at a toggle
    (dead-centre) configuration, where θ3 is not differentiable.
    """
    phi = np.atleast_1d(np.asarray(crank_angle, dtype=float))
    _, a, b, o4 = fourbar_points(phi, ground, crank, coupler, follower, ground_angle, branch, reference)
    ground, crank, coupler, follower, ground_angle = (np.asarray(v, dtype=float) for v in
                                                     (ground, crank, coupler, follower, ground_angle))
    psi = np.arctan2(b[..., 1] - a[..., 1], b[..., 0] - a[..., 0])
    w = b - o4
    along_coupler = np.stack([np.cos(psi), np.sin(psi)], -1)
    across_coupler = np.stack([-np.sin(psi), np.cos(psi)], -1)
    dg_dpsi = 2.0 * coupler * np.einsum("...i,...i", w, across_coupler)
    if np.any(np.abs(dg_dpsi) < 1e-12 * np.maximum(coupler * follower, 1e-300)):
        idx = np.flatnonzero(np.abs(dg_dpsi) < 1e-12 * coupler * follower)
        raise FourBarAssemblyError(f"four-bar at a toggle configuration (index {idx[0]}): θ3 is not "
                                   "differentiable there", indices=idx)
    crank_direction = np.stack([np.cos(phi), np.sin(phi)], -1)
    crank_normal = np.stack([-np.sin(phi), np.cos(phi)], -1)
    ground_direction = np.stack(np.broadcast_arrays(np.cos(ground_angle), np.sin(ground_angle)), -1)
    dg = {
        "crank_angle": 2.0 * crank * np.einsum("...i,...i", w, crank_normal),
        "crank": 2.0 * np.einsum("...i,...i", w, crank_direction),
        "coupler": 2.0 * np.einsum("...i,...i", w, along_coupler),
        "follower": np.broadcast_to(-2.0 * follower, phi.shape),
        "ground": -2.0 * np.einsum("...i,...i", w, np.broadcast_to(ground_direction, w.shape)),
    }
    out = {key: (-value / dg_dpsi).reshape(np.shape(crank_angle)) for key, value in dg.items()}
    out["crank_angle"] = out["crank_angle"] - 1.0
    return out


def check_fourbar(ground, crank, coupler, follower, tolerance: float = 1e-12) -> str:
    """Grashof classification of the four-bar; raises when a length is not positive."""
    lengths = np.array([ground, crank, coupler, follower], dtype=float)
    if np.any(~np.isfinite(lengths)) or np.any(lengths <= 0):
        raise FourBarAssemblyError(f"four-bar link lengths must be positive and finite, got {lengths}")
    shortest, longest = lengths.min(), lengths.max()
    p_plus_q = lengths.sum() - shortest - longest
    if shortest + longest < p_plus_q - tolerance:
        return "grashof"
    if shortest + longest > p_plus_q + tolerance:
        return "non-grashof"
    return "change-point"
