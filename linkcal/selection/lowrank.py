"""D-optimality (O1, ``log det``) of pose subsets by exact low-rank updates (thesis 6.2.1; beyond the thesis).

A pose's information ``M_k = F_kᵀ F_k`` has rank ``r`` (6 for full poses,
3 for positions), far below the ``n`` parameters. With ``B = A⁻¹`` the
inverse of a subset's information ``A``, the determinant lemma gives every
change the elimination and exchange searches consider from ``r × r`` or
``2r × 2r`` matrices of cross terms ``W_ab = F_a B F_bᵀ``:

- removing pose ``k``: ``det(A − M_k) / det A = det(I − W_kk)``;
- swapping selected pose ``i`` out and candidate ``c`` in:
  ``det(A − M_i + M_c) / det A = det [[I + W_cc, W_ci], [−W_ic, I − W_ii]]``.

So the gains of all removals (all swaps) of one step are one matrix
product and one batched determinant of small matrices, instead of one
``n × n`` eigenvalue problem per candidate. The update is exact for O1
with a full-rank pool (O1 is then a monotone function of ``log det`` in
both conventions). O2 to O4, and O5 in the ``jacobian`` convention
(``1 / tr A^(-1/2)``), depend on individual eigenvalues, which no low-rank
determinant gives: they keep the direct evaluation
(:mod:`linkcal.selection.search`). O5 in the ``thesis`` convention is
``1 / tr A⁻¹`` (A-optimality), which a Woodbury update would give exactly
too; it is not done here and keeps the direct evaluation as well.

The elimination search keeps ``B`` and the ``W_kk`` up to date by a rank-``r``
Woodbury downdate per removed pose and recomputes both from the summed
information every :data:`REFRESH` removals, so that rounding cannot
accumulate; the exchange search recomputes them from scratch every round
(one ``n × n`` Cholesky factorisation, cheap beside the round's swaps).
Ties are broken as the direct searches break them: the first candidate in
the search's order wins.
"""

from __future__ import annotations

import numpy as np

from linkcal.selection.common import pool_rank

__all__ = ["REFRESH", "pose_factors", "eliminate_log_det", "swap_gains", "exchange_log_det"]

#: the elimination search recomputes its inverse from the summed information every this many removals
REFRESH = 32
#: a removal that keeps less than this ``log det`` gain (a factor 1e-8 of the determinant) may leave a
#: rank-deficient subset: the elimination hands over to the direct evaluation there
LARGEST_LOSS = float(np.log(1e-8))
#: a pivot of ``M_k``'s factorisation below this fraction of its largest diagonal entry is rounding
FACTOR_RTOL = 1e-12


def pose_factors(information) -> np.ndarray:
    """Factors ``F_k`` ``(N, r, n)`` with ``F_kᵀ F_k = M_k``, by a batched pivoted Cholesky factorisation.

    ``r`` is the largest rank of the poses' matrices: the factorisation stops
    when every pose's remaining diagonal is below :data:`FACTOR_RTOL` of its
    largest diagonal entry (rounding, not a measured direction); a pose of
    lower rank gets rows of zeros, which change no determinant.
    """
    residual = np.array(information, dtype=float)
    n_poses, size, _ = residual.shape
    poses = np.arange(n_poses)
    floor = FACTOR_RTOL * np.diagonal(residual, axis1=1, axis2=2).max(axis=1)
    rows = []
    for _ in range(size):
        diagonal = np.diagonal(residual, axis1=1, axis2=2)
        pivot = np.argmax(diagonal, axis=1)
        value = diagonal[poses, pivot]
        significant = value > floor
        if not significant.any():
            break
        row = residual[poses, pivot, :] / np.sqrt(np.where(significant, value, np.inf))[:, None]
        residual -= row[:, :, None] * row[:, None, :]
        rows.append(row)
    if not rows:
        return np.zeros((n_poses, 1, size))
    return np.stack(rows, axis=1)


def _whitened(factors, total) -> np.ndarray:
    """``F_k C⁻ᵀ`` with ``C`` the Cholesky factor of ``total``, so that ``W_ab = G_a G_bᵀ``.

    Raises :class:`numpy.linalg.LinAlgError` when ``total`` is rank-deficient by the rule of
    :func:`linkcal.selection.common.pool_rank`: there the determinant is rounding, and the
    callers hand over to the direct evaluation, which ranks such subsets as the searches always have.
    """
    if pool_rank(total[None]) < len(total):
        raise np.linalg.LinAlgError("rank-deficient information")
    inverse_factor = np.linalg.inv(np.linalg.cholesky(total))
    return factors @ inverse_factor.T


def _log_det(matrices) -> np.ndarray:
    """``log det`` of a batch; −inf where a matrix is singular or not positive definite."""
    sign, value = np.linalg.slogdet(matrices)
    return np.where(sign > 0, value, -np.inf)


def eliminate_log_det(information, keep: int, refresh: int = REFRESH, factors=None):
    """The elimination search on O1 with a full-rank pool: remove the pose whose removal keeps the
    largest ``log det`` until ``keep`` are left (thesis 6.2.1).

    Every step computes all removals' gains ``log det(I − W_kk)`` in one
    batched ``r × r`` determinant; after a removal, ``B`` and every ``W_kk``
    take the removed pose's rank-``r`` Woodbury downdate, and every
    ``refresh`` removals both are recomputed from the summed information.

    Returns ``(current, removed, evaluations)``: the indices left (sorted), the removed ones in
    order and the removals evaluated. ``factors`` are :func:`pose_factors`' (computed when not
    given). Stops early, with fewer poses removed, when the poses left are rank-deficient or
    the best removal loses more than :data:`LARGEST_LOSS` (it may leave them so); the caller
    continues there with the direct evaluation, which ranks such subsets.
    """
    information = np.asarray(information, dtype=float)
    factors = pose_factors(information) if factors is None else factors
    rank = factors.shape[1]
    identity = np.eye(rank)[:, :, None]
    current = np.arange(len(information))
    removed, evaluations = [], 0
    while len(current) > keep:
        # from scratch: the poses left, whitened by their summed information (B = I in that frame);
        # pose index last (r, n, N), so that every operation below is on long contiguous rows
        try:
            whitened = np.ascontiguousarray(_whitened(factors[current], information[current].sum(axis=0))
                                            .transpose(1, 2, 0))
        except np.linalg.LinAlgError:
            break
        inverse = np.eye(whitened.shape[1])
        cross = np.einsum("ajk,bjk->abk", whitened, whitened)  # W_kk
        alive = np.ones(len(current), dtype=bool)
        singular = False
        for _ in range(min(refresh, len(current) - keep)):
            gains = np.where(alive, _log_det_last(identity - cross), -np.inf)
            worst = int(np.argmax(gains))
            if not gains[worst] > LARGEST_LOSS:
                # every removal loses (nearly) the full rank: the direct evaluation ranks them
                singular = True
                break
            evaluations += int(alive.sum())
            alive[worst] = False
            removed.append(int(current[worst]))
            # Woodbury downdate of B and of every W_kk by the removed pose
            # ((I − W_ww)⁻¹ = L Lᵀ folded into the direction: one product less per pose)
            step = np.linalg.cholesky(np.linalg.inv(identity[:, :, 0] - cross[:, :, worst]))
            direction = inverse @ whitened[:, :, worst].T @ step
            projected = direction.T[None] @ whitened  # (W_kw L)ᵀ, (r, r, N)
            cross += np.einsum("abk,cbk->ack", projected, projected)
            inverse = inverse + direction @ direction.T
        current = current[alive]
        if singular:
            break
    return current, removed, evaluations


def _log_det_last(matrices) -> np.ndarray:
    """``log det`` of symmetric matrices stored pose index last, ``(r, r, N)``, by an LDLᵀ factorisation
    vectorised over the poses; −inf where a matrix is not positive definite."""
    rank = matrices.shape[0]
    lower = np.zeros_like(matrices)
    pivots = np.empty((rank,) + matrices.shape[2:])
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(rank):
            scaled = lower[j, :j] * pivots[:j]  # L_jk d_k
            pivots[j] = matrices[j, j] - (lower[j, :j] * scaled).sum(axis=0)
            if j + 1 < rank:
                lower[j + 1:, j] = (matrices[j + 1:, j] - (lower[j + 1:, :j] * scaled[None]).sum(axis=1)) / pivots[j]
        value = np.log(pivots).sum(axis=0)
    return np.where((pivots > 0).all(axis=0), value, -np.inf)


def swap_gains(inside, others, fragile: float = 1e-6) -> np.ndarray:
    """``log det`` gains ``(k, o)`` of swapping each selected pose out and each candidate in.

    ``inside`` ``(k, r, n)`` and ``others`` ``(o, r, n)`` are whitened factors
    (``W_ab = G_a G_bᵀ``). By the Schur complement on the ``2r × 2r`` matrix
    of the module docstring, ``gain = log det(I − W_ii) + log det(I + W_cc +
    W_ci S_i W_ic)`` with ``S_i = (I − W_ii)⁻¹ = L_i L_iᵀ``: one matrix
    product for all cross terms and one batched ``r × r`` determinant. A
    pose whose removal alone loses more than a factor ``fragile`` of the
    determinant (``S_i`` large, the product ill-conditioned) gets the
    ``2r × 2r`` determinant itself.
    """
    k, rank, size = inside.shape
    o = len(others)
    identity = np.eye(rank)
    remaining = identity - inside @ inside.swapaxes(1, 2)
    removal = _log_det(remaining)
    stable = removal > np.log(fragile)
    factors = np.zeros_like(remaining)
    if stable.any():
        factors[stable] = np.linalg.cholesky(np.linalg.inv(remaining[stable]))
    folded = factors.swapaxes(1, 2) @ inside  # L_iᵀ G_i
    # projected[i, c] = W_ci L_i
    projected = (others.reshape(o * rank, size) @ folded.reshape(k * rank, size).T).reshape(o, rank, k, rank)
    projected = projected.transpose(2, 0, 1, 3)
    added = identity + others @ others.swapaxes(1, 2)
    gains = removal[:, None] + _log_det(added + projected @ projected.swapaxes(-1, -2))
    for i in np.flatnonzero(~stable):
        cross = others @ inside[i].T  # W_ci
        swap = np.empty((o, 2 * rank, 2 * rank))
        swap[:, :rank, :rank] = added
        swap[:, :rank, rank:] = cross
        swap[:, rank:, :rank] = -cross.swapaxes(1, 2)
        swap[:, rank:, rank:] = remaining[i]
        gains[i] = _log_det(swap)
    return gains


def exchange_log_det(information, selected, max_rounds: int, min_gain: float, factors=None):
    """Exchange rounds on O1 with a full-rank pool: apply the swap of largest ``log det`` gain until none
    gains more than ``min_gain``.

    Every round computes all ``keep × (N − keep)`` swap gains as ``2r × 2r``
    determinants of cross terms (module docstring); ties go to the lowest
    (position in ``selected``, position among the others) pair, as in the
    direct search. Returns ``(selected, evaluations, rounds, finished, swaps)``
    (``swaps``: the (pose out, pose in) pairs applied, in order);
    ``finished`` is False when a subset was rank-deficient (no inverse) and the
    caller must continue with the direct evaluation. ``factors`` as in :func:`eliminate_log_det`.
    """
    information = np.asarray(information, dtype=float)
    factors = pose_factors(information) if factors is None else factors
    n_poses, rank, _ = factors.shape
    selected = np.sort(np.asarray(selected, dtype=int))
    evaluations, rounds, swaps = 0, 0, []
    while rounds < max_rounds:
        outside = np.setdiff1d(np.arange(n_poses), selected)
        if outside.size == 0:
            return selected, evaluations, rounds, True, swaps
        try:
            whitened = _whitened(factors, information[selected].sum(axis=0))
        except np.linalg.LinAlgError:
            return selected, evaluations, rounds, False, swaps
        rounds += 1
        gains = swap_gains(whitened[selected], whitened[outside])
        evaluations += gains.size
        i, j = np.unravel_index(int(np.argmax(gains)), gains.shape)
        if not gains[i, j] > min_gain:
            return selected, evaluations, rounds, True, swaps
        swaps.append((int(selected[i]), int(outside[j])))
        selected = np.sort(np.concatenate([np.delete(selected, i), [outside[j]]]))
    return selected, evaluations, rounds, True, swaps
