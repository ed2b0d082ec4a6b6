"""Benchmarks of the library's kernels, each beside a naive in-run baseline.

Run with ``linkcal bench`` or ``make bench``; timings are never asserted in
unit tests. Each record has ``name``, ``seconds`` (best of several repeats),
``baseline_seconds`` (the naive way, same run) and ``thesis_seconds`` (what
the thesis reports for the same task, or None).
"""

from __future__ import annotations

import timeit
from dataclasses import asdict, dataclass

import numpy as np

from .data import MODELS, load_model

__all__ = ["BenchRecord", "run_benchmarks"]


@dataclass
class BenchRecord:
    name: str
    seconds: float
    baseline_seconds: float | None
    thesis_seconds: float | None
    note: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def _best(function, repeat: int = 5, number: int = 3) -> float:
    return min(timeit.repeat(function, repeat=repeat, number=number)) / number


def _forward_kinematics(n_poses: int, seed: int) -> list[BenchRecord]:
    rng = np.random.default_rng(seed)
    records = []
    for model in MODELS:
        chain = load_model(model)
        q = rng.uniform(-0.7, 0.7, size=(n_poses, chain.n_joints))
        vectorised = _best(lambda: chain.forward(q))
        loop = _best(lambda: [chain.forward(qi) for qi in q], repeat=3, number=1)
        records.append(BenchRecord(
            name=f"forward kinematics, model {model}, {n_poses} poses", seconds=vectorised,
            baseline_seconds=loop, thesis_seconds=None,
            note="baseline: one configuration at a time"))
    return records


def _identification_jacobians(n_poses: int, seed: int, symbolic: bool) -> list[BenchRecord]:
    from . import jacobians

    rng = np.random.default_rng(seed)
    chain = load_model(4)
    q = chain.random_configurations(rng, n_poses)
    n_params = len(chain.parameters)
    exact = _best(lambda: jacobians.exact_jacobian(chain, q))

    def naive_differences():
        # one forward-kinematics call per pose and perturbed parameter
        p = chain.parameters.nominal
        for qi in q:
            base = chain.forward(qi, p)
            for j in range(n_params):
                chain.forward(qi, p + np.eye(n_params)[j] * 1e-6) - base

    records = [
        BenchRecord(f"exact Jacobian, model 4, {n_poses} poses x {n_params} parameters", exact,
                    _best(naive_differences, repeat=1, number=1), None,
                    "baseline: forward differences one pose and one parameter at a time"),
        BenchRecord(f"method 3 Jacobian (vectorised differences), model 4, {n_poses} poses",
                    _best(lambda: jacobians.numeric_jacobian(chain, q)), None, None),
    ]
    if symbolic:
        import time

        start = time.perf_counter()
        for model in MODELS:
            other = load_model(model)
            q_model = other.random_configurations(rng, n_poses)
            for method in ("euler", "points"):
                jacobians.symbolic_jacobian(other, q_model, method=method)
        records.append(BenchRecord(f"symbolic methods 1 and 2, all four models, {n_poses} poses",
                                   time.perf_counter() - start, None, None, "single run"))
    return records


def run_benchmarks(n_poses: int = 120, seed: int = 0, symbolic: bool = False) -> list[BenchRecord]:
    """All benchmarks; ``symbolic`` adds the (slow, about a minute) sympy Jacobians."""
    return _forward_kinematics(n_poses, seed) + _identification_jacobians(n_poses, seed, symbolic)
