"""linkcal: kinematic calibration of serial DH / MDH chains with planar four-bar closures.

The package is split by audience, so that its layout shows its architecture.

The core, which a lab imports for its own robot:

- :mod:`linkcal.kinematics`: transforms and the DH / MDH link transform (thesis eq. 3.10), units, named
  parameters, chains as data with vectorised forward kinematics, chain files (read and write), four-bar
  closures (thesis 3.3), sympy models, pose errors (measured minus predicted poses and their RMS)
- :mod:`linkcal.identification`: identification Jacobians (the thesis's three methods and an exact one),
  ranks, dependent parameter groups and held-constant sets (thesis chapter 4)
- :mod:`linkcal.measurement`: pose tables, raw encoder and tracker logs, and the pipeline that pairs,
  filters and splits them (thesis chapter 5)
- :mod:`linkcal.selection`: observability criteria and pose-selection searches (thesis chapter 6)
- :mod:`linkcal.calibration`: bounded least-squares calibration with uncertainties, and the
  calibrate-and-verify workflow (thesis chapter 7)

Apart from the core, and never imported by it:

- :mod:`linkcal.thesis`: the thesis's own material (its four models, transcribed tables, the campaign twin,
  the planar study, the simulated calibration)
- :mod:`linkcal.book`: the companion book's machinery (notebooks, batch runs, scorecard, browser check,
  book tables and figures, benchmarks)
- :mod:`linkcal.cli`: the ``linkcal`` command line (parsing and printing only)

The names below are the public API; they load their modules on first use, so that ``import linkcal``
stays cheap.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> module that defines it
_PUBLIC = {
    "Chain": "linkcal.kinematics.chain",
    "load_chain": "linkcal.kinematics.chainfile",
    "write_chain": "linkcal.kinematics.chainwriter",
    "chain_from_urdf": "linkcal.kinematics.urdf",
    "write_urdf": "linkcal.kinematics.urdf",
    "export_urdf_into": "linkcal.kinematics.urdf",
    "urdf_diff": "linkcal.kinematics.urdf",
    "PoseSet": "linkcal.measurement.poses",
    "read_poses": "linkcal.measurement.poses",
    "write_poses": "linkcal.measurement.poses",
    "prepare_poses": "linkcal.measurement.pipeline",
    "identifiability_report": "linkcal.identification.identifiability",
    "pose_information": "linkcal.selection.search",
    "select": "linkcal.selection.select",
    "calibrate": "linkcal.calibration.fit",
    "calibrate_and_verify": "linkcal.calibration.workflow",
    "split_pose_set": "linkcal.calibration.workflow",
    "UnidentifiableError": "linkcal.calibration.workflow",
    "InputError": "linkcal.errors",
    "LinkcalError": "linkcal.errors",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'linkcal' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
