"""Thread count of a run and numba's threading layer."""
import numba

PARTICLES_PER_THREAD = 500


def choose_threads(requested, n_particles):
    """Threads for a run: the requested count (capped at the cores), or with 0 ("auto") one thread per
    500 particles up to all cores: on the OpenMP layer (``prefer_openmp``) a parallel region costs so
    little that two threads already pay off at 1 000 particles (docs/performance.md)."""
    cores = numba.config.NUMBA_NUM_THREADS
    if requested:
        return min(requested, cores)
    return max(1, min(cores, n_particles // PARTICLES_PER_THREAD))


def prefer_openmp():
    """Make numba run parallel regions on its OpenMP layer where it has one, unless the user chose a layer
    (NUMBA_THREADING_LAYER). A step runs three parallel regions; the TBB layer wakes its sleeping workers
    for each, while OpenMP's workers wait spinning for a moment between regions, so a region costs
    microseconds instead of a tenth of a millisecond (docs/performance.md). The layer changes no result:
    every region splits its work into the same fixed chunks whichever thread runs them."""
    if numba.config.THREADING_LAYER == "default":
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
