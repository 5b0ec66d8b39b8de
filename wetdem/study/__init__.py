"""Parameter studies on dask.distributed: ``wetdem study STUDY.toml`` (docs/studies.md).

A study is a sweep over bridge volume and dialect of one scene (and, where the study file asks, over the
time-step resolution ``steps_per_contact`` and over independent fillings ``seeds``): fixed-volume runs (every contact gets a
bridge of V_b; V_b = 0 is the dry run), migration runs whose initial water content matches the measured
water content of a fixed run, and any explicit runs. Each run is one task on a dask.distributed cluster —
a LocalCluster on this machine by default (one worker process per core, a thread per run unless the study
file asks for more: docs/studies.md, "Threads"), or an existing
cluster given by its scheduler address — and writes its own folder::

    OUT/settle/settled.npz, done.json         the shared settled start (when [settle] is on; with
                                                study.seeds one per seed, OUT/settle-s<seed>/)
    OUT/<run>/fields.nc, series.nc, scene.toml, checkpoint.npz   as ``wetdem run``
    OUT/<run>/study.nc                          fields + run scalars + water-content windows, with
                                                length-1 dimensions mode, dialect, bridge_volume
                                                (and steps_per_contact, seed when swept)
    OUT/<run>/done.json                         written last: the run is complete

``done.json`` carries a key (a hash of the resolved scene's values in any order, its files named relative
to the run's folder, and the study settings) and the names of the scene's keys; a re-run skips every run whose done.json holds
the same key, and redoes any other (a run killed before done.json — or one whose settings changed — is not
complete). Scene keys added to wetdem after a run was made do not make it stale while they hold their
defaults (a new key's default keeps the old behaviour), so finished runs committed with a study stay
valid across versions and checkouts. A run that fails is reported with its error; the others go
on. Finally the study.nc files are combined per mode with ``xarray.open_mfdataset(...,
combine="by_coords")`` (a hypercube over dialect × bridge_volume) and the modes are stacked on a
``mode`` dimension (outer join, NaN where a combination was not run) into ``OUT/<name>.nc``.

In a migration run the ``bridge_volume`` coordinate of study.nc is the bridge volume of the fixed run
whose water content it matches (so the runs stand side by side); the mean initial liquid per particle
(the coordinate of the run's own fields.nc, ``wetdem.analysis.study_bridge_volume``) is the variable
``initial_liquid_per_particle``.

Modules, one job each (client side → worker side, one way):

    spec      the study file: schema, load_study, plan
    cluster   the dask client, the progress line, run_study
    tasks     the worker side: settle_task, run_task (the outputs of ``wetdem run`` through wetdem.io)
    windows   LiquidWindows, the observer of the water content in consecutive time windows
    dataset   study.nc of one run (numbers from wetdem.analysis)
    combine   OUT/<name>.nc, the summary, the results table
    command   ``wetdem study`` (main)
"""
from .cluster import ProgressLine, run_study
from .combine import combine, format_table, write_summary
from .command import main
from .dataset import study_dataset
from .spec import DIALECT_NAMES, MODES, STUDY_KEYS, THREAD_OVERRIDES, load_study, plan
from .tasks import run_task, settle_task
from .windows import LiquidWindows

__all__ = ["DIALECT_NAMES", "MODES", "STUDY_KEYS", "THREAD_OVERRIDES", "LiquidWindows", "ProgressLine", "combine",
           "format_table", "load_study", "main", "plan", "run_study", "run_task", "settle_task", "study_dataset",
           "write_summary"]
