"""Errors that the CLI turns into one-paragraph messages and exit codes."""

from __future__ import annotations


class HsmcError(Exception):
    """Base class for errors reported to the user without a traceback."""

    exit_code = 1


class ScenarioError(HsmcError):
    """Invalid input: a scenario, an override or a model that cannot be used (exit code 2).

    The message names the file, the key path and what was expected.
    """

    exit_code = 2

    def __init__(self, source: str, key: str | None, message: str):
        self.source = source
        self.key = key
        self.detail = message
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")


class ModelError(HsmcError):
    """A model that does not fit the class of eq. (1); the caller re-raises it as a ScenarioError."""

    exit_code = 2


class RecordingError(HsmcError, ValueError):
    """A recording that cannot be trusted or read: missing, empty, truncated, foreign,
    misnamed or corrupted (exit code 2). The message names the file and what is wrong.

    A ValueError too, which is what ``readback`` raised for such files before."""

    exit_code = 2

    def __init__(self, path, message: str):
        self.path = str(path)
        self.detail = message
        super().__init__(f"{path}: {message}")
