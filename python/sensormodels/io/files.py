"""Writing output files whole or not at all: each file (:func:`atomic`), and a command's set of
files (:func:`all_or_nothing`)."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import TypeVar

from ..errors import FileFormatError, InvalidArgumentError, ShapeError

T = TypeVar("T")

#: The files written in the current :func:`all_or_nothing` block, in order, each with the
#: backup of what it replaced (None where it was new).
_WRITTEN: ContextVar[list[tuple[Path, Path | None]] | None] = ContextVar("written", default=None)


def _beside(path: Path, kind: str) -> Path:
    """A fresh name in ``path``'s folder with its suffix (writers choose the format by it)."""
    return path.with_name(f".{path.stem}.{kind}.{os.getpid()}.{uuid.uuid4().hex[:8]}{path.suffix}")


@contextmanager
def atomic(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; moved onto ``path`` when the block ends,
    removed when it raises, so that ``path`` is never half written (an interrupted run, a
    failing plot). Inside :func:`all_or_nothing` what it replaces is kept until that ends."""
    path = Path(path)
    tmp = _beside(path, "tmp")
    try:
        yield tmp
        written = _WRITTEN.get()
        if written is not None:
            backup = _beside(path, "old") if path.exists() else None
            if backup is not None:
                os.replace(path, backup)
            written.append((path, backup))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def all_or_nothing() -> Iterator[None]:
    """A block whose output files (written through :func:`atomic`) stand together: if the block
    raises, each is removed, or put back as it was before the block, so that a command that
    fails on its third output leaves no first two behind. Files written stay readable within the
    block (a report reads back the pictures it embeds)."""
    written: list[tuple[Path, Path | None]] = []
    token = _WRITTEN.set(written)
    try:
        yield
    except BaseException:
        for path, backup in reversed(written):
            if backup is None:
                path.unlink(missing_ok=True)
            else:
                os.replace(backup, path)
        raise
    else:
        for _, backup in written:
            if backup is not None:
                backup.unlink(missing_ok=True)
    finally:
        _WRITTEN.reset(token)


def as_file_error(path: str | Path, build: Callable[[], T]) -> T:
    """``build()``, a refusal of what a file held (an argument or shape error from the object
    built of it, such as a scan geometry of NaN) raised as the reader's: a FileFormatError
    naming ``path``."""
    try:
        return build()
    except (InvalidArgumentError, ShapeError) as exc:
        raise FileFormatError(path, str(exc)) from None
