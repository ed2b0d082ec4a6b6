"""linkcal: kinematic calibration of serial DH / MDH chains with planar four-bar closures.

One module per idea:

- :mod:`linkcal.transforms`: homogeneous transforms, the DH / MDH link transform (thesis eq. 3.10)
- :mod:`linkcal.parameters`: named parameter vectors (nominal values, bounds, held flags)
- :mod:`linkcal.chain`: chains as data and vectorised forward kinematics
- :mod:`linkcal.chainfile`: reading chain YAML files with precise errors
- :mod:`linkcal.fourbar`: the parallelogram and planar four-bar closures (thesis 3.3)
- :mod:`linkcal.symbolic`: sympy forward kinematics (independent check, symbolic Jacobians)
- :mod:`linkcal.chainwriter`: writing chains (truth files, calibrated models) back to YAML
- :mod:`linkcal.jacobians`: identification Jacobians, the thesis's three methods and an exact one
- :mod:`linkcal.identifiability`: ranks, dependent parameter groups, held-constant sets (chapter 4)
- :mod:`linkcal.encoders`, :mod:`linkcal.tracker`: joint encoders and the optical tracker's tool fit
- :mod:`linkcal.logs`: reading and validating raw encoder and tracker logs
- :mod:`linkcal.campaign`: the digital twin that records the synthetic measurement campaign
- :mod:`linkcal.measurement`: synchronisation, filtering and splitting of measured poses (chapter 5)
- :mod:`linkcal.criteria`, :mod:`linkcal.selection`: pose-selection criteria and searches (chapter 6)
- :mod:`linkcal.planar`: the two-link planar pose-selection study (thesis 6.4)
- :mod:`linkcal.calibration`: bounded least-squares calibration with uncertainties (chapter 7)
- :mod:`linkcal.simulation`: simulated calibration with one error source at a time (thesis 7.3)
- :mod:`linkcal.data`: the project's data folder (models, campaign, transcribed thesis tables)
- :mod:`linkcal.tables`, :mod:`linkcal.plotting`: tables and figures for the book
- :mod:`linkcal.notebooks`, :mod:`linkcal.batch`: chapters as notebooks, golden notebooks, batch runs
- :mod:`linkcal.bookcheck`: the built book checked in headless Chromium
- :mod:`linkcal.bench`: benchmarks
- :mod:`linkcal.cli` and ``*_cli`` modules: the ``linkcal`` command line
"""

from .chain import Chain
from .chainfile import load_chain
from .data import load_model

__all__ = ["Chain", "load_chain", "load_model"]
__version__ = "0.1.0"
