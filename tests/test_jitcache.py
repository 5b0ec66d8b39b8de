"""wetdem.jitcache: a cached kernel follows an edit of a callee in another module of its package."""
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

A = """from numba import njit

from .b import value


@njit(cache=True)
def kernel():
    return value() + 0
"""
B = """from numba import njit


@njit
def value():
    return {}
"""
REGISTER = """import os

from wetdem.jitcache import register

register(os.path.dirname(os.path.abspath(__file__)))
"""


def _toy(tmp_path, registered):
    pkg = tmp_path / "toy"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(REGISTER if registered else "")
    (pkg / "a.py").write_text(A)
    (pkg / "b.py").write_text(B.format(1))
    return pkg


def _run(tmp_path, cache_dir=None):
    """toy.a.kernel() in a new process (no .pyc files, so an edit of the same size within one second is
    seen by Python); its value and whether numba loaded it from the cache."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=os.pathsep.join([str(tmp_path), ROOT]), NUMBA_DEBUG_CACHE="1")
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    res = subprocess.run([sys.executable, "-B", "-c", "import toy.a; print('value', toy.a.kernel())"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    value = int(res.stdout.split("value ")[-1])
    return value, "data loaded from" in res.stdout


@pytest.mark.parametrize("cache_dir", [None, "numba-cache"])
def test_edit_of_a_callee_module_recompiles_the_cached_kernel(tmp_path, cache_dir):
    pkg = _toy(tmp_path, registered=True)
    cache = None if cache_dir is None else tmp_path / cache_dir
    assert _run(tmp_path, cache) == (1, False)          # compiled
    assert _run(tmp_path, cache) == (1, True)           # loaded from the cache
    (pkg / "b.py").write_text(B.format(2))              # only the callee's file changes
    assert _run(tmp_path, cache) == (2, False)          # recompiled: the new value
    assert _run(tmp_path, cache) == (2, True)
    where = cache if cache is not None else pkg / "__pycache__"
    assert any(name.endswith(".nbi") for _, _, files in os.walk(where) for name in files)
    if cache is not None:                               # NUMBA_CACHE_DIR is respected
        assert not (pkg / "__pycache__").exists() or not any(
            n.endswith(".nbi") for n in os.listdir(pkg / "__pycache__"))


def test_without_the_registration_numba_runs_the_stale_kernel(tmp_path):
    """numba's own stamp is the kernel's file alone: the reason for wetdem.jitcache."""
    pkg = _toy(tmp_path, registered=False)
    assert _run(tmp_path) == (1, False)
    (pkg / "b.py").write_text(B.format(2))
    assert _run(tmp_path) == (1, True)                  # the old constant, from the cache


def test_wetdem_registers_its_package_first():
    import wetdem
    from numba.core import caching
    from wetdem import engine, jitcache
    root = os.path.normcase(os.path.realpath(os.path.dirname(wetdem.__file__)))
    assert root in jitcache._roots
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    assert list(impl._locator_classes[:3]) == list(jitcache.LOCATORS)
    locator = engine.run_chunk._cache._impl.locator
    assert isinstance(locator, jitcache.LOCATORS)
    from wetdem.capillary_laws import tables_fingerprint
    assert locator.get_source_stamp() == ("wetdem.jitcache", jitcache.tree_stamp(root), tables_fingerprint())
