"""linkcal: kinematic calibration of serial DH / MDH chains with planar four-bar closures.

One module per idea:

- :mod:`linkcal.transforms`: homogeneous transforms, the DH / MDH link transform (thesis eq. 3.10)
- :mod:`linkcal.parameters`: named parameter vectors (nominal values, bounds, held flags)
- :mod:`linkcal.chain`: chains as data and vectorised forward kinematics
- :mod:`linkcal.chainfile`: reading chain YAML files with precise errors
- :mod:`linkcal.fourbar`: the parallelogram and planar four-bar closures (thesis 3.3)
- :mod:`linkcal.symbolic`: sympy forward kinematics (independent check, symbolic Jacobians)
- :mod:`linkcal.data`: the project's data folder (models, transcribed thesis tables)
- :mod:`linkcal.plotting`: figures of the linkage and the four-bar
- :mod:`linkcal.cli`: the ``linkcal`` command line
"""

from .chain import Chain
from .chainfile import load_chain
from .data import load_model

__all__ = ["Chain", "load_chain", "load_model"]
__version__ = "0.1.0"
