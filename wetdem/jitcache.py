"""numba's on-disk cache, invalidated by any edit of the package (not only of the kernel's own file).

numba stamps a ``cache=True`` kernel with a hash of the one file that defines it. A kernel that calls
into another module (``engine.run_chunk`` → ``capillary.force``) therefore keeps loading its old machine
code after an edit of the callee's file alone. The locators here stamp every kernel whose source lies under
a registered package root with a hash of every ``.py`` file under that root, so any edit of the package
recompiles its kernels (once; the new code is cached again).

Where the cache lives is unchanged: ``NUMBA_CACHE_DIR`` when the user set it, else the ``__pycache__``
beside the source, else numba's user-wide cache folder (numba's own order). ``register`` must run before
the first ``@njit(cache=True)`` of the package is decorated (``wetdem/__init__.py`` does it first).
"""
import hashlib
import os
import threading

from numba.core import caching

_roots = []                 # registered package roots (absolute, normalised)
_stamps = {}                # root -> stamp, computed once per process
_extras = []                # callables whose value joins every stamp (add_stamp)
_lock = threading.Lock()


def tree_stamp(root):
    """SHA-256 over the relative path and the content of every .py file under ``root`` (sorted), as hex."""
    digest = hashlib.sha256()
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                digest.update(os.path.relpath(path, root).replace(os.sep, "/").encode())
                digest.update(b"\0")
                with open(path, "rb") as fh:
                    digest.update(hashlib.sha256(fh.read()).digest())
    return digest.hexdigest()


def _stamp(root):
    with _lock:
        if root not in _stamps:
            _stamps[root] = tree_stamp(root)
        return _stamps[root]


def _root_of(py_file):
    path = os.path.normcase(os.path.realpath(py_file))
    for root in _roots:
        if path.startswith(root + os.sep):
            return root
    return None


class TreeStamp:
    """The source stamp of a kernel under a registered root: the hash of the root's .py files and the
    values of the ``add_stamp`` callables, taken when numba compares it with a cache index or saves one.
    numba asks for the stamp when a kernel is decorated, at import, before a capillary law registered by
    the user's own module could count; so the value is read late, and what numba stores is plain."""

    def __init__(self, root):
        self.root = root

    def value(self):
        return ("wetdem.jitcache", _stamp(self.root)) + tuple(extra() for extra in _extras)

    def __eq__(self, other):
        return self.value() == (other.value() if isinstance(other, TreeStamp) else other)

    def __ne__(self, other):
        return not self == other

    def __hash__(self):
        return hash(self.value())

    def __reduce__(self):
        return tuple, (self.value(),)


class _TreeStamped:
    """Mixin: a numba locator whose source stamp is the hash of the whole registered package tree."""

    @classmethod
    def from_function(cls, py_func, py_file):
        root = _root_of(py_file)
        if root is None:
            return None
        self = super().from_function(py_func, py_file)
        if self is not None:
            self._tree_root = root
        return self

    def get_source_stamp(self):
        return TreeStamp(self._tree_root)


class TreeUserProvidedCacheLocator(_TreeStamped, caching.UserProvidedCacheLocator):
    """In ``NUMBA_CACHE_DIR`` (when set)."""


class TreeInTreeCacheLocator(_TreeStamped, caching.InTreeCacheLocator):
    """In the ``__pycache__`` beside the source (when writable)."""


class TreeUserWideCacheLocator(_TreeStamped, caching.UserWideCacheLocator):
    """In numba's user-wide cache folder."""


LOCATORS = (TreeUserProvidedCacheLocator, TreeInTreeCacheLocator, TreeUserWideCacheLocator)


def _install():
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")
    classes = impl._locator_classes
    if classes[:len(LOCATORS)] != list(LOCATORS):
        classes[:0] = [c for c in LOCATORS if c not in classes]


def add_stamp(extra):
    """Make ``extra()`` (a str, cheap to call) part of the stamp of every kernel under the registered roots:
    a kernel cached while ``extra()`` had another value is compiled anew. wetdem.capillary_laws adds the
    fingerprint of its tables, so a process that registered a law of its own never loads kernels compiled
    without it."""
    if extra not in _extras:
        _extras.append(extra)


def register(root):
    """Stamp the cached kernels of every module under the folder ``root`` with the hash of its .py files.
    Call it before the package's first ``@njit(cache=True)`` is decorated. Functions elsewhere keep numba's
    own locators (the stamp of their own file)."""
    root = os.path.normcase(os.path.realpath(root))
    with _lock:
        if root not in _roots:
            _roots.append(root)
    _install()
    return root
