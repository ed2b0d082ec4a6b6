"""The two-degree-of-freedom planar pose-selection study (thesis 6.4), vectorised.

A planar arm of two revolute joints and two links (``data/models/textbook/
planar_2r.yaml``: joint offsets o1, o2 and link lengths L1, L2, one unit
each) measured by the x and y of its end-effector. The thesis's simulation
(6.4, steps 1a-3), for each case of thesis Table 6.16:

1. ``repeats`` times: draw ``available + verification`` joint pairs uniformly
   over a full turn; compute the true positions; add normal noise to the
   joint angles and to each position component; the first ``available``
   poses are the pool, the rest verify;
2. ``subsets`` times per pool (the baseline): a random ``selected`` of the
   pool; its criteria; a start model = true parameters plus normal noise;
   calibrate from it; the RMS position error before and after calibration
   and on the verification poses; the parameter errors;
3. per criterion: the elimination search keeps ``selected`` of the pool, and
   the same evaluation follows.

Everything is batched: all pools at once, all subsets' criteria in one
eigenvalue call, the elimination search of all pools in lockstep
(:func:`linkcal.selection.search.elimination_search_batch`) and every calibration of
a case in one Levenberg-Marquardt loop (:func:`fit_positions`), which solves
the ``position`` objective of :func:`linkcal.calibration.fit.calibrate` for many
problems at once. Random draws come from one ``numpy.random.Generator`` in a
fixed order, so a case is reproducible from its seed.

Choices the thesis does not state (book chapter 6 argues each):

- the number of baseline subsets per pool equals the number of repeats
  (Table 6.16's single "averaged calculations" count; the case times agree);
- the calibrations are unbounded (the thesis's case-1 parameter errors of
  more than one unit rule out bounds of ±0.5);
- one start model per pool is shared by the five criteria's calibrations;
- the selection Jacobian (``rows``): ``"pose"`` uses the tool-frame
  differential rows dx, dy and δz (the thesis's augmented Jacobian of a
  pose; its printed criteria require the δz row), ``"position"`` only the
  measured x and y;
- RMS (``rms``): ``"component"`` pools the x and y errors over the poses, as
  the thesis's chapter 7 does for translations; ``"euclidean"`` is the RMS of
  the distance (√2 times larger); ``"mean_distance"`` the mean distance;
- angle errors are wrapped to (−π, π].
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from linkcal.errors import InputError
from linkcal.identification import jacobians
from linkcal.kinematics.chain import Chain
from linkcal.kinematics.chainfile import load_chain
from linkcal.kinematics.pose_errors import wrap_angle
from linkcal.progress import progress_bar, progress_enabled  # progress_enabled: part of this module's API
from linkcal.selection.criteria import CRITERIA, check_convention, criteria_from_information, information_matrices
from linkcal.selection.search import elimination_search_batch
from linkcal.thesis.models import DATA_DIR, load_thesis_table

__all__ = ["PLANAR_CHAIN_FILE", "QUANTITIES", "RMS_DEFINITIONS", "JACOBIAN_ROWS", "MINIMUM_POSES",
           "PlanarCase", "PlanarNoise", "PlanarCaseResult", "planar_chain", "thesis_cases", "fit_positions",
           "draw_pools", "selection_blocks", "position_rms", "simulate_case", "simulate_study", "sweep_cases",
           "progress_enabled", "difference_error", "thesis_difference"]

PLANAR_CHAIN_FILE = DATA_DIR / "models" / "textbook" / "planar_2r.yaml"
#: the evaluation quantities of every calibration (lengths in the chain's unit, angles in rad)
QUANTITIES = ("initial_rms", "final_rms", "verification_rms", "length_error", "rotation_error",
              "parameter_error")
RMS_DEFINITIONS = ("component", "euclidean", "mean_distance")
JACOBIAN_ROWS = ("pose", "position")
#: four parameters, two measured coordinates per pose (thesis 6.4)
MINIMUM_POSES = 2
_POSE_ROWS = [0, 1, 5]  # dx, dy, δz of the tool-frame differential Jacobian


def _progress(iterable, total: int, description: str, progress: bool | None):
    return progress_bar(iterable, total=total, description=description, progress=progress, delay=0.0)


def planar_chain(link_length: float = 1.0, bound: float | None = None) -> Chain:
    """The planar arm of thesis 6.4 with links of ``link_length``; ``bound`` replaces the file's ±0.5."""
    if not link_length > 0:
        raise InputError(f"the link length must be positive, got {link_length}", "--link-length")
    chain = load_chain(PLANAR_CHAIN_FILE)
    parameters = chain.parameters
    nominal = np.where(parameters.length_mask, link_length, parameters.nominal)
    bounds = parameters.bound if bound is None else np.full(len(parameters), float(bound))
    return replace(chain, parameters=replace(parameters, nominal=nominal, bound=bounds))


@dataclass(frozen=True)
class PlanarCase:
    """One simulated case (thesis Table 6.16): pool size, poses kept, verification poses, repetitions.

    ``subsets`` is the number of random baseline subsets per pool (the
    thesis's inner loop count, not printed; default ``repeats``).
    """

    number: int
    available: int
    selected: int
    verification: int
    repeats: int
    subsets: int

    def __post_init__(self):
        if not MINIMUM_POSES <= self.selected <= self.available:
            raise InputError(f"case {self.number}: cannot select {self.selected} of {self.available} poses "
                             f"(at least {MINIMUM_POSES})")
        if self.verification < 1 or self.repeats < 1 or self.subsets < 1:
            raise InputError(f"case {self.number}: verification poses, repeats and subsets must be positive")

    @property
    def ratio(self) -> float:
        """Poses selected over the minimum number of poses (the abscissa of thesis Figures 6.2, 6.3)."""
        return self.selected / MINIMUM_POSES

    def scaled(self, factor: float) -> "PlanarCase":
        """The same case with ``factor`` times the pools (repeats), at least one; subsets per pool unchanged."""
        return replace(self, repeats=max(1, int(round(self.repeats * factor))))


def thesis_cases(repeats: tuple[int, ...] | None = None) -> dict[int, PlanarCase]:
    """The four cases of thesis Table 6.16 (read from ``data/thesis/table_6_16.csv``).

    ``repeats`` overrides the averaging counts (default the thesis's 50, 20, 20, 20).
    """
    table = load_thesis_table("table_6_16")
    cases = {}
    for i, row in enumerate(table.itertuples(index=False)):
        count = int(row.averaged_calculations) if repeats is None else int(repeats[i])
        cases[int(row.case)] = PlanarCase(int(row.case), int(row.poses_available), int(row.poses_selected),
                                          int(row.poses_verification), count, count)
    return cases


@dataclass(frozen=True)
class PlanarNoise:
    """Standard deviations of the normal noise (thesis 6.4: 0.1 each).

    ``joints`` (rad) on each measured joint angle, ``position`` (length unit)
    on each measured coordinate, ``parameters`` (rad or length unit) on each
    parameter of the start model.
    """

    joints: float = 0.1
    position: float = 0.1
    parameters: float = 0.1

    @classmethod
    def uniform(cls, level: float) -> "PlanarNoise":
        if not level >= 0:
            raise InputError(f"the noise level must be non-negative, got {level}", "--noise")
        return cls(level, level, level)


def fit_positions(chain: Chain, q, measured, start, max_iterations: int = 200, tolerance: float = 1e-12,
                  axes=(0, 1)) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fits of many position-only problems at once (Levenberg-Marquardt, unbounded).

    ``q`` ``(B, k, n_joints)``, ``measured`` ``(B, k, len(axes))`` measured
    positions (the ``axes`` of the world frame), ``start`` ``(B, P)``. Each
    problem minimises the sum of squared position residuals over all of the
    chain's parameters (the ``position`` objective of
    :func:`linkcal.calibration.fit.calibrate`, without bounds). Marquardt's
    damping ``μ diag(JᵀJ)`` is divided by 3 after a successful step and
    doubled after a failed one, per problem; a problem stops when its step
    is below ``tolerance`` relative to the parameters, its cost stops
    falling, or it fits exactly. Returns ``(values (B, P), converged (B,))``.
    """
    q = np.asarray(q, dtype=float)
    measured = np.asarray(measured, dtype=float)
    values = np.array(start, dtype=float, copy=True)
    n_problems, k = q.shape[:2]
    n_params = values.shape[1]
    axes = list(axes)

    def evaluate(index):
        rows = q[index].reshape(-1, q.shape[-1])
        p = np.repeat(values[index], k, axis=0)
        predicted, jac = jacobians.positions_and_jacobian(chain, rows, p)
        predicted, jac = predicted[:, axes], jac[:, axes]
        residual = measured[index].reshape(-1, len(axes)) - predicted
        return residual.reshape(len(index), -1), jac.reshape(len(index), -1, n_params)

    everything = np.arange(n_problems)
    residual, jac = evaluate(everything)
    cost = np.einsum("br,br->b", residual, residual)
    damping = np.full(n_problems, 1e-3)
    active = cost > 0
    converged = ~active
    for _ in range(max_iterations):
        index = np.flatnonzero(active)
        if index.size == 0:
            break
        a = np.einsum("bri,brj->bij", jac[index], jac[index])
        g = np.einsum("bri,br->bi", jac[index], residual[index])
        diagonal = np.einsum("bii->bi", a)
        diagonal = diagonal + 1e-12 * diagonal.max(axis=1, keepdims=True) + 1e-300
        step = np.linalg.solve(a + damping[index, None, None] * (diagonal[:, :, None] * np.eye(n_params)),
                               g[..., None])[..., 0]
        old = values[index].copy()
        values[index] = old + step
        new_residual, new_jac = evaluate(index)
        new_cost = np.einsum("br,br->b", new_residual, new_residual)
        accept = new_cost < cost[index]
        good, bad = index[accept], index[~accept]
        values[bad] = old[~accept]
        decrease = cost[good] - new_cost[accept]
        residual[good], jac[good], cost[good] = new_residual[accept], new_jac[accept], new_cost[accept]
        damping[good] /= 3.0
        damping[bad] *= 2.0
        small_step = np.linalg.norm(step, axis=1) <= tolerance * (np.linalg.norm(old, axis=1) + tolerance)
        done = np.zeros(index.size, dtype=bool)
        done[accept] = (decrease <= tolerance * cost[good] + 1e-300) | (cost[good] <= 1e-28)
        done |= small_step
        stuck = damping[index] > 1e16
        converged[index[done]] = True
        active[index[done | stuck]] = False
    return values, converged


def draw_pools(chain: Chain, rng: np.random.Generator, n_pools: int, n_poses: int, noise: PlanarNoise):
    """Random pools: joints over a full turn, true positions, noisy joints and positions (thesis 6.4, 1a-1d).

    Returns ``(q_true, q_measured, xy_measured)`` of shapes ``(n_pools,
    n_poses, 2)``; draws in this order: joints, joint noise, position noise.
    """
    q_true = rng.uniform(-np.pi, np.pi, size=(n_pools, n_poses, chain.n_joints))
    xy_true = chain.forward(q_true.reshape(-1, chain.n_joints))[:, :2, 3].reshape(n_pools, n_poses, 2)
    q_measured = q_true + rng.normal(0.0, noise.joints, size=q_true.shape)
    xy_measured = xy_true + rng.normal(0.0, noise.position, size=xy_true.shape)
    return q_true, q_measured, xy_measured


def selection_blocks(chain: Chain, q, rows: str = "pose", p=None) -> np.ndarray:
    """Per-pose identification Jacobian blocks of the planar arm for the criteria, ``q.shape[:-1] + (r, P)``.

    ``rows="pose"``: the tool-frame differential rows dx, dy, δz (``r = 3``,
    the other three are zero for a planar arm); ``"position"``: the world x, y
    of the end-effector (``r = 2``), what the simulation measures.
    """
    if rows not in JACOBIAN_ROWS:
        raise InputError(f"unknown Jacobian rows {rows!r}; use one of {', '.join(JACOBIAN_ROWS)}", "--rows")
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, q.shape[-1])
    if rows == "pose":
        blocks = jacobians.exact_jacobian(chain, flat, p)[:, _POSE_ROWS]
    else:
        blocks = jacobians.position_jacobian(chain, flat, p)[:, :2]
    return blocks.reshape(q.shape[:-1] + blocks.shape[1:])


def position_rms(errors, definition: str = "component") -> np.ndarray:
    """RMS of position errors ``(..., k, 2)`` over the k poses, by ``definition`` (:data:`RMS_DEFINITIONS`)."""
    errors = np.asarray(errors, dtype=float)
    if definition == "component":
        return np.sqrt(np.mean(errors**2, axis=(-2, -1)))
    if definition == "euclidean":
        return np.sqrt(np.mean(np.sum(errors**2, axis=-1), axis=-1))
    if definition == "mean_distance":
        return np.mean(np.linalg.norm(errors, axis=-1), axis=-1)
    raise InputError(f"unknown RMS definition {definition!r}; use one of {', '.join(RMS_DEFINITIONS)}", "--rms")


@dataclass
class PlanarCaseResult:
    """All evaluations of one case; lengths in the chain's unit, angles in rad.

    ``pool_criteria[c]`` ``(repeats,)``: criterion c of each whole pool.
    ``baseline[key]`` ``(repeats, subsets)`` for the random subsets and
    ``selected[c][key]`` ``(repeats,)`` for the elimination search with
    criterion c; keys are the criteria (``"O1"`` … ``"O5"``, the subset's
    values) and :data:`QUANTITIES`. ``initial_rms_by_definition[d]``
    ``(repeats, subsets)``: the baseline's initial RMS under each RMS
    definition.
    """

    case: PlanarCase
    noise: PlanarNoise
    rows: str
    convention: str
    rms: str
    link_length: float
    pool_criteria: dict
    baseline: dict
    selected: dict
    initial_rms_by_definition: dict
    converged_fraction: float
    seconds: float
    extra: dict = field(default_factory=dict)

    def baseline_mean(self, key: str) -> tuple[float, float]:
        """Mean over all baseline subsets and its standard error (across pools, whose subsets share poses)."""
        per_pool = self.baseline[key].mean(axis=1)
        return float(per_pool.mean()), _standard_error(per_pool)

    def selected_mean(self, criterion: str, key: str) -> tuple[float, float]:
        """Mean over the pools for the elimination search with ``criterion``, and its standard error."""
        values = self.selected[criterion][key]
        return float(values.mean()), _standard_error(values)

    def pool_mean(self, criterion: str) -> tuple[float, float]:
        values = self.pool_criteria[criterion]
        return float(values.mean()), _standard_error(values)

    def percentage_change(self, criterion: str, key: str) -> tuple[float, float]:
        """``100 (baseline − criterion) / baseline`` of the means (thesis Tables 6.23, 6.24), and its SE.

        Positive: the criterion's poses do better than random ones. The
        standard error is the delta-method one of a ratio of paired means
        (pool by pool), so the pools' common poses cancel.
        """
        b = self.baseline[key].mean(axis=1)
        c = self.selected[criterion][key]
        ratio = c.mean() / b.mean()
        n = len(b)
        se = np.std(c - ratio * b, ddof=1) / (np.sqrt(n) * b.mean()) if n > 1 else np.nan
        return float(100 * (1 - ratio)), float(100 * se)

    def as_dict(self) -> dict:
        """Means (and standard errors under ``"standard_errors"``), JSON-ready."""
        keys = QUANTITIES + CRITERIA
        baseline = {k: self.baseline_mean(k) for k in keys}
        criteria = {c: {k: self.selected_mean(c, k) for k in QUANTITIES + ("criterion",)} for c in self.selected}
        return {
            "case": self.case.number, "available": self.case.available, "selected": self.case.selected,
            "verification": self.case.verification, "repeats": self.case.repeats, "subsets": self.case.subsets,
            "noise": {"joints": self.noise.joints, "position": self.noise.position,
                      "parameters": self.noise.parameters},
            "link_length": self.link_length, "rows": self.rows, "convention": self.convention, "rms": self.rms,
            "units": {"length": "chain unit (link length 1)", "angle": "rad"},
            "baseline": {k: v[0] for k, v in baseline.items()},
            "criteria": {c: {k: v[0] for k, v in d.items()} for c, d in criteria.items()},
            "pool_criteria": {c: self.pool_mean(c)[0] for c in self.pool_criteria},
            "standard_errors": {"baseline": {k: v[1] for k, v in baseline.items()},
                                "criteria": {c: {k: v[1] for k, v in d.items()} for c, d in criteria.items()}},
            "converged_fraction": self.converged_fraction, "seconds": self.seconds,
        }


def difference_error(error: float, repeats: int, thesis_repeats: int) -> float:
    """Standard deviation of (ours − the thesis's) for a mean over pools (book chapter 6).

    The thesis gives no standard errors; its Monte Carlo error is taken as ours scaled from our
    ``repeats`` pools to its ``thesis_repeats``, and the two add in quadrature.

    Parameters
    ----------
    error : float
        Standard error of our mean (any unit).
    repeats, thesis_repeats : int
        Pools averaged here and in the thesis (thesis Table 6.16).

    Returns
    -------
    float
        In the unit of ``error``.
    """
    return float(np.hypot(error, error * np.sqrt(repeats / thesis_repeats)))


def thesis_difference(thesis_value: float, mean: float, error: float, repeats: int,
                      thesis_repeats: int) -> tuple[float, float]:
    """Our mean against the thesis's value: relative difference (%) and
    ``z = (ours − thesis) / difference_error`` (``|z| < 2`` is agreement within Monte Carlo error)."""
    z = (mean - thesis_value) / difference_error(error, repeats, thesis_repeats)
    return 100 * (mean / thesis_value - 1), z


def _standard_error(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else float("nan")


def _evaluate(chain, truth, q_cal, xy_cal, q_ver, xy_ver, start, rms):
    """Calibrate every problem and evaluate it (thesis 6.4, steps g vi-ix and j iii-vi)."""
    values, converged = fit_positions(chain, q_cal, xy_cal, start)
    n, k = q_cal.shape[:2]

    def errors(q, xy, p):
        rows = q.reshape(-1, q.shape[-1])
        predicted = chain.forward(rows, np.repeat(p, q.shape[1], axis=0))[:, :2, 3]
        return xy - predicted.reshape(xy.shape)

    initial = errors(q_cal, xy_cal, start)
    difference = values - truth
    lengths = chain.parameters.length_mask
    difference[:, ~lengths] = wrap_angle(difference[:, ~lengths])
    out = {
        "initial_rms": position_rms(initial, rms),
        "final_rms": position_rms(errors(q_cal, xy_cal, values), rms),
        "verification_rms": position_rms(errors(q_ver, xy_ver, values), rms),
        "length_error": np.abs(difference[:, lengths]).mean(axis=1),
        "rotation_error": np.abs(difference[:, ~lengths]).mean(axis=1),
    }
    out["parameter_error"] = 0.5 * (out["length_error"] + out["rotation_error"])
    by_definition = {d: position_rms(initial, d) for d in RMS_DEFINITIONS}
    return out, by_definition, converged


def simulate_case(case: PlanarCase, noise: PlanarNoise = PlanarNoise(), rng: np.random.Generator | None = None,
                  link_length: float = 1.0, rows: str = "pose", convention: str = "thesis",
                  rms: str = "component", criteria=CRITERIA) -> PlanarCaseResult:
    """One case of the thesis's simulation (thesis 6.4, Table 6.16), fully batched.

    Draws, in order: the pools (:func:`draw_pools`), the baseline subsets
    (``repeats × subsets × available`` uniforms, ranked), the baseline start
    models, then one start model per pool for the criteria. Returns a
    :class:`PlanarCaseResult`.
    """
    check_convention(convention)
    if rms not in RMS_DEFINITIONS:
        raise InputError(f"unknown RMS definition {rms!r}; use one of {', '.join(RMS_DEFINITIONS)}", "--rms")
    timer = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    chain = planar_chain(link_length)
    truth = chain.parameters.nominal
    n, d, k, v, subset_count = case.repeats, case.available, case.selected, case.verification, case.subsets
    _, q_meas, xy_meas = draw_pools(chain, rng, n, d + v, noise)
    q_pool, xy_pool, q_ver, xy_ver = q_meas[:, :d], xy_meas[:, :d], q_meas[:, d:], xy_meas[:, d:]
    information = information_matrices(
        selection_blocks(chain, q_pool, rows).reshape(n * d, -1, len(truth))).reshape(n, d, len(truth), len(truth))
    m = len(truth)
    pool_criteria = criteria_from_information(information.sum(axis=1), m, convention)

    subsets = np.sort(np.argsort(rng.random((n, subset_count, d)), axis=2)[:, :, :k], axis=2)
    baseline_criteria = _subset_criteria(information, subsets, m, convention)
    baseline_start = truth + rng.normal(0.0, noise.parameters, size=(n, subset_count, len(truth)))
    criteria_start = truth + rng.normal(0.0, noise.parameters, size=(n, len(truth)))

    chosen = {c: elimination_search_batch(information, k, c, m, convention) for c in criteria}

    pools = np.concatenate([np.repeat(np.arange(n), subset_count)] + [np.arange(n) for _ in criteria])
    poses = np.concatenate([subsets.reshape(n * subset_count, k)] + [chosen[c] for c in criteria])
    starts = np.concatenate([baseline_start.reshape(n * subset_count, -1)] + [criteria_start for _ in criteria])
    results, by_definition, converged = _evaluate(
        chain, truth, q_pool[pools[:, None], poses], xy_pool[pools[:, None], poses],
        q_ver[pools], xy_ver[pools], starts, rms)

    baseline = {key: value[:n * subset_count].reshape(n, subset_count) for key, value in results.items()}
    baseline |= {c: baseline_criteria[c] for c in CRITERIA}
    selected = {}
    for i, c in enumerate(criteria):
        part = slice(n * subset_count + i * n, n * subset_count + (i + 1) * n)
        selected[c] = {key: value[part] for key, value in results.items()}
        selected[c]["criterion"] = _subset_criteria(information, chosen[c][:, None], m, convention)[c][:, 0]
    return PlanarCaseResult(
        case=case, noise=noise, rows=rows, convention=convention, rms=rms, link_length=link_length,
        pool_criteria=pool_criteria, baseline=baseline, selected=selected,
        initial_rms_by_definition={key: value[:n * subset_count].reshape(n, subset_count)
                                   for key, value in by_definition.items()},
        converged_fraction=float(converged.mean()), seconds=time.perf_counter() - timer,
        extra={"selected_poses": chosen, "q_pool": q_pool})


def _subset_criteria(information, subsets, m, convention):
    """Criteria of subsets ``(n, s, k)`` of each pool's information ``(n, d, P, P)``, shape ``(n, s)``."""
    pools = np.arange(len(information))[:, None, None]
    totals = information[pools, subsets].sum(axis=2)
    return criteria_from_information(totals, m, convention)


def simulate_study(cases, noise: PlanarNoise = PlanarNoise(), seed: int = 0, progress: bool | None = None,
                   **options) -> dict[int, PlanarCaseResult]:
    """Several cases, each with its own generator seeded ``(seed, case number)``; a progress bar on a terminal."""
    cases = list(cases.values()) if isinstance(cases, dict) else list(cases)
    out = {}
    for case in _progress(cases, len(cases), "planar cases", progress):
        out[case.number] = simulate_case(case, noise, np.random.default_rng([seed, case.number]), **options)
    return out


def sweep_cases(selected_counts, repeats: int, subsets: int | None = None, verification: int = 40,
                pool_factor: int = 2, minimum_pool: int = 10) -> list[PlanarCase]:
    """Cases for a finer sweep of pose counts: a pool of ``max(pool_factor·k, minimum_pool)`` for each k."""
    subsets = repeats if subsets is None else subsets
    return [PlanarCase(100 + i, max(pool_factor * k, minimum_pool), int(k), verification, repeats, subsets)
            for i, k in enumerate(selected_counts)]
