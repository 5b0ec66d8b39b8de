"""Write-to-temporary-then-rename, so a run killed mid-write leaves the previous complete file."""
import os
import tempfile
from contextlib import contextmanager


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
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=suffix, dir=folder)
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


def write_text(path, text):
    """Write a text file atomically (OSError names ``path`` on failure)."""
    try:
        with atomic_path(path, ".txt") as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), path) from None
