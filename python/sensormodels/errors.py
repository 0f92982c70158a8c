"""Exceptions of sensormodels.

Every error names the argument, file or line at fault and says what was expected. The Rust
core's errors arrive here through one conversion in the binding crate: its ``InvalidArgument``
becomes :class:`InvalidArgumentError`, its ``Shape`` :class:`ShapeError`, and a caught Rust panic
:class:`InternalError` (a bug of ours, never a crash of the interpreter).
"""

from __future__ import annotations

from pathlib import Path


class SensorModelsError(Exception):
    """Base class of every error raised by sensormodels."""


class InvalidArgumentError(SensorModelsError, ValueError):
    """An argument has a value outside its domain."""


class ShapeError(InvalidArgumentError):
    """An array argument has the wrong shape or length."""


class FileFormatError(SensorModelsError, ValueError):
    """A data file does not follow its format; the message names the file and line."""

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class InternalError(SensorModelsError, RuntimeError):
    """A Rust panic caught at the boundary: a bug in sensormodels, please report it."""
