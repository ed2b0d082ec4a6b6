"""Former home of :mod:`linkcal.kinematics.pose_errors`, kept as a re-export for notebooks made before the move.

New code imports :mod:`linkcal.kinematics.pose_errors`, which sits below both measurement and calibration.
"""

from linkcal.kinematics.pose_errors import *  # noqa: F401,F403
from linkcal.kinematics.pose_errors import __all__  # noqa: F401
