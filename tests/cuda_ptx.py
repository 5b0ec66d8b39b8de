"""Compile every kernel of the CUDA driver to PTX (sm_90) with the argument types of its real launches,
on a machine without a GPU: the simulator cannot tell whether the shared physics functions compile for the
device, this can.

``python cuda_ptx.py record types.pkl`` (with NUMBA_ENABLE_CUDASIM=1 NUMBA_DISABLE_JIT=1): run the test
scenes of tests/test_cuda.py for a few steps on the simulator and record each kernel's argument types.
``python cuda_ptx.py compile types.pkl`` (numba-cuda with its NVVM, the [cuda] extra; no simulator): compile
each recorded kernel signature to PTX. Prints one line per kernel and exits non-zero on the first failure.
"""
import os
import pickle
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def record(out):
    import numba
    from numba import cuda

    import wetdem
    from wetdem.cuda import kernels
    from test_cuda import (periodic_box, rough_spinning_cell, seam_cluster, viscous_evaporating_box, wet_periodic_box,
                           wet_seam_cluster)

    def host(a):
        if hasattr(a, "_ary"):                  # a simulator device array
            return a._ary
        if isinstance(a, tuple):
            return type(a)(*(host(x) for x in a))
        return a

    seen = {}

    class Recorder:
        def __init__(self, name, kernel):
            self.name, self.kernel = name, kernel

        def __getitem__(self, config):
            launch = self.kernel[config]

            def call(*args):
                seen.setdefault(self.name, set()).add(tuple(numba.typeof(host(a)) for a in args))
                return launch(*args)
            return call

    for name in dir(kernels):
        value = getattr(kernels, name)
        if type(value).__name__ == "FakeCUDAKernel":
            setattr(kernels, name, Recorder(name, value))
    assert cuda.is_available()
    for build in (seam_cluster, rough_spinning_cell, periodic_box, wet_seam_cluster, wet_periodic_box,
                  viscous_evaporating_box):
        scene = build()
        scene["simulation"]["device"] = "cuda"
        wetdem.Simulation(scene).advance(3)
    with open(out, "wb") as f:
        pickle.dump(seen, f)
    print(f"recorded {sum(len(v) for v in seen.values())} signatures of {len(seen)} kernels")


def compile_all(path):
    from numba import cuda
    import numba.cuda.dispatcher as dispatcher

    class TargetDevice:                         # device functions ask the current device for its compute
        compute_capability = (9, 0)             # capability; there is none here: compile for an H100

    dispatcher.get_current_device = lambda: TargetDevice()
    from wetdem.cuda import kernels
    with open(path, "rb") as f:
        seen = pickle.load(f)
    for name in sorted(seen):
        for sig in seen[name]:
            ptx, _ = cuda.compile_ptx(getattr(kernels, name).py_func, sig, cc=(9, 0))
            print(f"{name}: {len(ptx)} characters of PTX")


if __name__ == "__main__":
    {"record": record, "compile": compile_all}[sys.argv[1]](sys.argv[2])
