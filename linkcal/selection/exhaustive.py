"""The exhaustive search's kernel: every subset, streamed in rank-indexed chunks (thesis 6.2.3).

A subset of ``keep`` of ``n`` poses is named by its ``d = n − keep``
left-out poses, a combination in lexicographic order. Each combination is
split into a *prefix* of ``p`` poses and a *tail* of ``t = d − p`` poses.
The tails' summed information matrices are computed once, in lexicographic
order (at most :data:`TAIL_ROWS` of them); the tails that can follow a
prefix ending at pose ``j`` — those starting after ``j`` — are a contiguous
suffix of that table. So every subset's information is ``total − S_prefix −
S_tail``, two subtractions whatever ``d`` is, and a chunk of the search is a
range of prefix ranks: chunks are independent, can run anywhere
(:func:`exhaustive_distributed`) and their best subsets merge by the same
tie rule as one pass (the first in lexicographic order wins).

Scores: with a full-rank pool, O1 is a monotone function of ``log det``,
which comes from a batched Cholesky factorisation (log of the diagonal),
cheaper than ``slogdet``'s LU; the other criteria need the eigenvalues
(batched ``eigvalsh``).
"""

from __future__ import annotations

import math

import numpy as np

from linkcal.selection.criteria import criteria_from_singular_values

__all__ = ["TAIL_ROWS", "unrank_combination", "split_of", "prefix_ranks", "exhaustive_chunk", "merge_best",
           "exhaustive_distributed"]

#: at most this many tail combinations (their summed matrices) are held in memory
TAIL_ROWS = 1 << 14


def unrank_combination(n: int, r: int, rank: int) -> list[int]:
    """The ``rank``-th (0-based) ``r``-combination of ``range(n)`` in lexicographic order."""
    out, start = [], 0
    for position in range(r):
        for value in range(start, n):
            below = math.comb(n - value - 1, r - position - 1)
            if rank < below:
                out.append(value)
                start = value + 1
                break
            rank -= below
    return out


def _successor(combination: list[int], n: int) -> bool:
    """Advance ``combination`` to the next one in lexicographic order; False after the last."""
    r = len(combination)
    for i in range(r - 1, -1, -1):
        if combination[i] < n - r + i:
            combination[i] += 1
            for j in range(i + 1, r):
                combination[j] = combination[j - 1] + 1
            return True
    return False


def split_of(n: int, drop: int, tail_rows: int = TAIL_ROWS) -> tuple[int, int]:
    """``(p, t)``: the longest tail whose table has at most ``tail_rows`` rows, the rest prefix."""
    tail = drop
    while tail > 1 and math.comb(n, tail) > tail_rows:
        tail -= 1
    return drop - tail, tail


def prefix_ranks(n: int, drop: int, tail_rows: int = TAIL_ROWS) -> int:
    """The number of prefixes (the ranks a chunk is a range of)."""
    prefix, _ = split_of(n, drop, tail_rows)
    return math.comb(n, prefix)


def exhaustive_chunk(information, keep: int, m: int, wanted=("O1",), convention: str = "jacobian",
                     prefixes: tuple[int, int] | None = None, batch: int = 8192,
                     tail_rows: int = TAIL_ROWS) -> dict:
    """The best subset per criterion among those whose prefix rank lies in ``prefixes``.

    Parameters
    ----------
    information : array (N, n, n)
        Per-pose information matrices.
    keep, m : int
        Poses kept; rank of the pool (the criteria's m).
    wanted : tuple of str
        Criteria.
    prefixes : (start, stop), optional
        Range of prefix ranks (default all, :func:`prefix_ranks`).
    batch : int
        Subsets evaluated per batched factorisation.

    Returns
    -------
    dict
        ``{criterion: (value, rank of the left-out combination, left-out poses (d,))}`` and
        ``"evaluated"``: the subsets evaluated. ``value`` is the criterion, or the log
        determinant for O1 alone with a full-rank pool (monotone in O1).
    """
    information = np.asarray(information, dtype=float)
    n, size = len(information), information.shape[-1]
    drop = n - keep
    prefix_length, tail_length = split_of(n, drop, tail_rows)
    start, stop = (0, math.comb(n, prefix_length)) if prefixes is None else prefixes
    flat = information.reshape(n, size * size)
    total = flat.sum(axis=0)
    if tail_length:
        tails = np.array(list(_combinations(n, tail_length)), dtype=np.intp)
        tail_sums = flat[tails].sum(axis=1)
    else:
        tails, tail_sums = np.zeros((1, 0), dtype=np.intp), np.zeros((1, size * size))
    # the tails starting at pose j or later are the rows from first_tail[j] on
    first_tail = np.searchsorted(tails[:, 0], np.arange(n + 1)) if tail_length else np.zeros(n + 1, dtype=int)
    log_det = tuple(wanted) == ("O1",) and m == size
    best = {c: (-np.inf, -1, None) for c in wanted}
    evaluated = 0
    if start >= stop:
        return best | {"evaluated": 0}
    prefix = unrank_combination(n, prefix_length, start)
    rank = start
    for rank in range(start, stop):
        first = first_tail[prefix[-1] + 1] if prefix else 0
        if first < len(tail_sums):
            remaining = total - flat[prefix].sum(axis=0) if prefix else total
            for low in range(first, len(tail_sums), batch):
                high = min(low + batch, len(tail_sums))
                totals = (remaining - tail_sums[low:high]).reshape(-1, size, size)
                values = _log_det(totals) if log_det else criteria_from_singular_values(
                    np.sqrt(np.clip(np.linalg.eigvalsh(totals), 0.0, None)), m, convention)
                for c in wanted:
                    row = values if log_det else values[c]
                    i = int(np.argmax(row))
                    if row[i] > best[c][0]:
                        left_out = np.array(prefix + tails[low + i].tolist(), dtype=np.intp)
                        best[c] = (float(row[i]), _rank_of(left_out, n), left_out)
                evaluated += high - low
        if rank + 1 < stop and not _successor(prefix, n):
            break
    return best | {"evaluated": evaluated}


def _combinations(n: int, r: int):
    import itertools

    return itertools.combinations(range(n), r)


def _rank_of(combination, n: int) -> int:
    """The lexicographic rank of an ``r``-combination of ``range(n)`` (inverse of unranking)."""
    r, rank, start = len(combination), 0, 0
    for position, value in enumerate(combination):
        rank += sum(math.comb(n - v - 1, r - position - 1) for v in range(start, int(value)))
        start = int(value) + 1
    return rank


def _log_det(totals) -> np.ndarray:
    """Log determinants of a batch; a singular matrix (Cholesky fails) gets −inf."""
    try:
        factors = np.linalg.cholesky(totals)
    except np.linalg.LinAlgError:
        sign, log_det = np.linalg.slogdet(totals)
        return np.where(sign > 0, log_det, -np.inf)
    return 2 * np.log(np.diagonal(factors, axis1=-2, axis2=-1)).sum(axis=-1)


def merge_best(parts, wanted) -> dict:
    """Merge chunks' results: the largest value; on a tie the lowest rank (the one-pass rule)."""
    merged = {c: (-np.inf, -1, None) for c in wanted}
    evaluated = 0
    for part in parts:
        evaluated += part["evaluated"]
        for c in wanted:
            value, rank, left_out = part[c]
            if left_out is None:
                continue
            if value > merged[c][0] or (value == merged[c][0] and rank < merged[c][1]):
                merged[c] = (value, rank, left_out)
    return merged | {"evaluated": evaluated}


def exhaustive_distributed(information, keep: int, m: int, wanted, convention: str, scheduler: str,
                           chunks: int | None = None) -> dict:
    """:func:`exhaustive_chunk` over ranges of prefix ranks on a Dask cluster, merged.

    Parameters
    ----------
    scheduler : str
        Address of a running Dask scheduler (``tcp://host:port``).
    chunks : int, optional
        Number of tasks (default four per worker thread, at least one).
    """
    from linkcal.errors import InputError

    try:
        from distributed import Client
    except ImportError:
        raise InputError("a scheduler needs Dask distributed: pip install 'dask[distributed]'") from None
    n = len(information)
    total_prefixes = prefix_ranks(n, n - keep)
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    futures = []
    try:
        threads = sum(client.nthreads().values()) or 1
        count = max(1, min(total_prefixes, chunks or 4 * threads))
        edges = np.linspace(0, total_prefixes, count + 1).round().astype(int)
        shared = client.scatter(np.asarray(information, dtype=float), broadcast=True)
        futures = [client.submit(exhaustive_chunk, shared, keep, m, tuple(wanted), convention,
                                 (int(a), int(b)), pure=False, retries=0)
                   for a, b in zip(edges[:-1], edges[1:]) if b > a]
        return merge_best(client.gather(futures), wanted)
    except BaseException:
        client.cancel(futures, force=True)
        raise
    finally:
        client.close()
