"""Memory a run may take: what would not fit is refused, with the key that asks for it, before it is
allocated (a fields bin of 1 nm, a billion particles)."""
import os

from .errors import SceneError

FALLBACK_BYTES = 8 * 2 ** 30      # when the system does not say how much memory is available


def available_bytes():
    """Memory available now [bytes]: psutil's estimate if it is installed, else the free physical pages
    (os.sysconf), else FALLBACK_BYTES."""
    try:
        import psutil
        return int(psutil.virtual_memory().available)
    except ImportError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return FALLBACK_BYTES


def size_text(nbytes):
    """``nbytes`` in the largest binary unit that keeps it at least 1 (B, KiB, ... EiB)."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024.0:
            return f"{value:.3g} {unit}"
        value /= 1024.0
    return f"{value:.3g} EiB"


def check_fits(key, nbytes, what, value=None):
    """SceneError naming ``key`` when ``nbytes`` (what ``what`` takes) exceed the available memory."""
    free = available_bytes()
    if nbytes > free:
        raise SceneError(key, f"{what} would take {size_text(nbytes)} of memory ({int(nbytes)} bytes), more "
                         f"than the {size_text(free)} available", value)
