"""Signals for ``wetdem run``: SIGINT, SIGTERM and SIGHUP stop a run at a safe point.

``installed()`` (used by ``wetdem run`` only, in the main thread only; the previous handlers come back
afterwards) makes each of these signals raise :class:`Interrupted` at once, except inside a
``deferred()`` section (every file write, and the whole of ``Simulation.run``), where the signal is only
recorded. The record is acted on at the end of the outermost deferred section or at an explicit safe
point, ``check()`` (the top of each iteration of Simulation.run's loop). Whoever catches Interrupted (or
another error that ends the run) calls ``stopping()``: later signals are then recorded and never raised,
so the clean-up (a checkpoint, the one-line message) cannot itself be interrupted. Without
``installed()`` nothing changes: library use of Simulation keeps Python's default behaviour
(KeyboardInterrupt at any moment on Ctrl-C).

Python takes half a second or more to import numpy, numba and wetdem before ``wetdem run`` begins; ``early()``
(at the top of wetdem/__init__.py, and only in a process started as ``wetdem run``) records a signal of
that moment, and ``wetdem run`` acts on it at its first ``check()``.
"""
import os
import signal
import sys
import threading
from contextlib import contextmanager

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_local = threading.local()          # the deferred depth, per thread (signals reach the main thread only)
_state = {"installed": False, "pending": None, "stopping": False}


class Interrupted(BaseException):
    """A signal stopped the run. ``signum``: the signal; ``message``: what was kept (wetdem.runner)."""

    def __init__(self, signum, message=None):
        self.signum = signum
        self.message = message
        super().__init__(message or f"stopped by {signal_name(signum)}")


def signal_name(signum):
    """SIGINT, SIGTERM, ... for a signal number."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _depth():
    return getattr(_local, "depth", 0)


def _handler(signum, frame):
    """Record the signal; raise Interrupted now unless inside a deferred section or once stopping."""
    _record(signum, frame)
    if _depth() == 0 and not _state["stopping"]:
        raise Interrupted(_state["pending"])


def _record(signum, frame):
    """early()'s handler: remember the first signal."""
    if _state["pending"] is None:
        _state["pending"] = signum


def _started_as_wetdem_run():
    """Whether this process is ``wetdem run ...`` or ``python -m wetdem.cli run ...``."""
    argv = list(getattr(sys, "orig_argv", ()))
    if "-m" in argv:
        return argv[argv.index("-m") + 1:][:2] == ["wetdem.cli", "run"]
    return os.path.basename(sys.argv[0]) == "wetdem" and sys.argv[1:2] == ["run"]


def early():
    """In a process started as ``wetdem run`` (main thread): record SIGINT, SIGTERM and SIGHUP from now
    until ``installed()`` takes over, so a signal while Python imports the package is not a traceback."""
    if threading.current_thread() is threading.main_thread() and _started_as_wetdem_run():
        for signum in SIGNALS:
            signal.signal(signum, _record)


def check():
    """A safe point: raise Interrupted for a recorded signal (not once stopping). The record stays until
    ``stopping()``, so an Interrupted that something swallowed (an exception in a finalizer is only
    printed) is raised again at the next safe point."""
    if _state["pending"] is not None and not _state["stopping"]:
        raise Interrupted(_state["pending"])


def stopping():
    """The run is stopping (whoever caught Interrupted or another error and now writes what is kept and
    reports it): from now on signals are only recorded."""
    _state["stopping"] = True


@contextmanager
def deferred():
    """A section a signal does not break into: it is recorded and acted on at the end of the outermost
    section (not when the section ends by an exception) or at a ``check()`` inside it. Also a decorator."""
    _local.depth = _depth() + 1
    try:
        yield
    finally:
        _local.depth -= 1
    if _local.depth == 0:
        check()


@contextmanager
def installed():
    """The stopping handlers for SIGINT, SIGTERM and SIGHUP while the block runs (main thread only;
    elsewhere, or when already installed, nothing changes); the previous handlers afterwards."""
    if threading.current_thread() is not threading.main_thread() or _state["installed"]:
        yield
        return
    previous = {signum: signal.signal(signum, _handler) for signum in SIGNALS}
    previous_hook = sys.unraisablehook
    _state.update(installed=True, stopping=False)      # a signal early() recorded stays pending

    def unraisable(info):
        """An Interrupted raised where Python cannot pass it on (a callback of numba's compiler) is not
        printed: the signal stays recorded, and the next check() raises it again."""
        if not isinstance(info.exc_value, Interrupted):
            previous_hook(info)

    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _state.update(installed=False, pending=None, stopping=False)
