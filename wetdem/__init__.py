"""wetdem: discrete element method for weakly wetted granular materials."""
from .interrupt import early

early()           # `wetdem run` only: a signal while the package is imported is acted on when the run begins

import os as _os  # noqa: E402

from . import jitcache as _jitcache  # noqa: E402

_jitcache.register(_os.path.dirname(_os.path.abspath(__file__)))   # before any @njit(cache=True) module

from .threads import prefer_openmp  # noqa: E402

prefer_openmp()   # before any parallel region runs

from . import capillary  # noqa: E402,F401  (contract: wetdem.capillary.force / rupture_distance)
from .errors import SceneError, SimulationError  # noqa: E402
from .scene import load_scene  # noqa: E402
from .simulation import Simulation  # noqa: E402

__all__ = ["load_scene", "Simulation", "SceneError", "SimulationError", "capillary"]
__version__ = "0.1.0"
