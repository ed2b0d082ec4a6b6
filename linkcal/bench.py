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


def run_benchmarks(n_poses: int = 120, seed: int = 0) -> list[BenchRecord]:
    """All benchmarks (later chapters add Jacobians, searches and calibration)."""
    return _forward_kinematics(n_poses, seed)
