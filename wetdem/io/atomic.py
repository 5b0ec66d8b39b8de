"""Write-to-temporary-then-rename, so a run killed mid-write leaves the previous complete file.

Temporary files are named ``.wetdem-tmp-*`` (``TMP_PREFIX``): wetdem.runner removes stale ones, and only
those, while it holds the folder's lock. A write is a ``wetdem.interrupt.deferred`` section: a signal
waits for it to finish (or fail) and never leaves a half-closed netCDF file or a held file lock behind.
``inputs_key`` is the key a resumable output folder keeps in its done.json.
"""
import errno
import hashlib
import json
import os
import shutil
import tempfile
from contextlib import contextmanager

from ..interrupt import deferred

TMP_PREFIX = ".wetdem-tmp-"
SPARE_BYTES = 2 ** 20       # a write that failed with less free space than its size plus this: a full disk


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync(path, directory=False):
    try:
        fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path, suffix=""):
    """Yield a temporary path in the target's folder; on success it replaces ``path`` in one rename.

    The temporary file is flushed to disk before the rename and the folder after it, so the target is
    always either the previous complete file or the new complete one (also after a kill -9 or a crash);
    a failed write removes the temporary file and leaves the target alone."""
    with deferred():
        folder = os.path.dirname(os.path.abspath(path))
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=suffix, dir=folder)
        os.close(fd)
        try:
            yield tmp
            os.chmod(tmp, 0o666 & ~_umask())      # mkstemp makes 0600; outputs get the usual permissions
            _fsync(tmp)
            os.replace(tmp, path)
            _fsync(folder, directory=True)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)


def write_failure(exc, path, nbytes=0):
    """The error to raise for a failed write of ``path`` (about ``nbytes`` long): an OSError naming
    ``path``. netCDF4/HDF5 report a full disk as something else ("Permission denied", "NetCDF: HDF
    error"), so with less free space left in the folder than ``nbytes`` plus 1 MiB it is ENOSPC. Any
    other non-OSError is returned as it is."""
    try:
        full = shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free < nbytes + SPARE_BYTES
    except OSError:
        full = False
    if full:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)
    if isinstance(exc, OSError):
        return OSError(exc.errno, exc.strerror or str(exc), path)
    return exc


def write_text(path, text):
    """Write a text file atomically (OSError names ``path`` on failure)."""
    try:
        with atomic_path(path, ".txt") as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
    except OSError as exc:
        raise write_failure(exc, path, len(text)) from None


def inputs_key(*parts):
    """The key of a folder's outputs: the first 16 hex digits of SHA-256 over the JSON of each part (dict
    keys sorted, anything else by str). Equal inputs give equal keys: a run that finds its key in done.json
    is complete."""
    h = hashlib.sha256()
    for part in parts:
        h.update(json.dumps(part, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def file_sha256(path):
    """SHA-256 of a file's bytes (hex): the identity of an input file (a run's start, a settled filling)."""
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()
