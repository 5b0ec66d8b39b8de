"""The CUDA driver (simulation.device = "cuda"): wetdem.engine's time step on one NVIDIA GPU through
numba-cuda (the [cuda] extra), calling the CPU driver's physics functions as device functions. Under
numba's CUDA simulator (NUMBA_ENABLE_CUDASIM=1, with NUMBA_DISABLE_JIT=1 so that those functions run as
Python) it runs on the CPU, slowly, for the tests."""
from ..errors import SceneError


def check_device():
    """A SceneError naming simulation.device when no GPU can be used here (before any work is done)."""
    try:
        from numba import cuda
        available = cuda.is_available()
    except ImportError:
        available = False
    if not available:
        raise SceneError("simulation.device", "no CUDA GPU is usable here (numba.cuda.is_available() is false): "
                         "install the [cuda] extra on a machine with an NVIDIA GPU and driver, or set "
                         "simulation.device = \"cpu\"", "cuda")


def device_engine(sim):
    """The DeviceEngine of ``sim`` (wetdem.cuda.driver)."""
    from .driver import DeviceEngine
    return DeviceEngine(sim)
