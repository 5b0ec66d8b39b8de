"""Exceptions that carry the offending scene key, so the command line can print one clear line."""


class SceneError(ValueError):
    """A scene key holds a value that cannot be used.

    ``key`` is the dotted path of the offending key (``"material.density"``), ``value`` its value.
    """

    def __init__(self, key, message, value=None):
        self.key = key
        self.value = value
        shown = "" if value is None else f" (got {value!r})"
        super().__init__(f"{key}: {message}{shown}")


class SimulationError(RuntimeError):
    """The run cannot go on without losing data (an unstable step, a bridge lost by the list)."""


class OutFolderError(SceneError):
    """The output folder belongs to something else (another run, a live run, the scene itself): refused
    before any work, and nothing is written there (no error.txt)."""
