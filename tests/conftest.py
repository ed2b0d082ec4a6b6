"""Shared fixtures: the thesis's four models and seeded random configurations."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from linkcal.thesis.models import MODELS, load_model  # noqa: E402


@pytest.fixture(scope="session")
def models():
    return {n: load_model(n) for n in MODELS}


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_joints(rng, n):
    """Configurations inside the ranges the book draws (J1, J2 ±40°, J4, J5 ±60°)."""
    limits = np.radians([40.0, 40.0, 60.0, 60.0])
    return rng.uniform(-limits, limits, size=(n, 4))


def perturbed_parameters(chain, rng, fraction=0.5, held=()):
    """Nominal values with every parameter but ``held`` moved within ± ``fraction`` of its bound.

    The library's perturbed start (:func:`linkcal.calibration.workflow.perturbed_start`), the truth of
    the tests' synthetic measurements; ``held`` defaults to none, whatever the chain holds.
    """
    from linkcal.calibration.workflow import perturbed_start

    return perturbed_start(chain.parameters.with_held(held), rng, fraction)


@pytest.fixture(autouse=True)
def _no_record_folder_of_other_runs(monkeypatch):
    """Tests that record made-up values must not write them into a folder of real runs' records (the
    portability check sets LINKCAL_RECORD_TO for the golden notebooks' kernels, not for tests)."""
    monkeypatch.delenv("LINKCAL_RECORD_TO", raising=False)
