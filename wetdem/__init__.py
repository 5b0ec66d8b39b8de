"""wetdem: discrete element method for weakly wetted granular materials."""
from . import capillary  # noqa: F401  (contract: wetdem.capillary.force / rupture_distance)
from .errors import SceneError, SimulationError
from .scene import load_scene
from .simulation import Simulation

__all__ = ["load_scene", "Simulation", "SceneError", "SimulationError", "capillary"]
__version__ = "0.1.0"
