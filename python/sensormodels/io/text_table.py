"""Whitespace-separated text tables of numbers, the form of many datasets' logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FileFormatError


def read_numbers(path: Path, columns: int) -> np.ndarray:
    """The rows ``(n, columns)`` of a text table: blank lines and ``#`` comments skipped, a line
    of anything else than ``columns`` numbers an error naming the file and line, and a table
    without rows an error."""
    if not path.is_file():
        raise FileFormatError(path, "no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not a text table ({exc})") from None
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        try:
            values = [float(v) for v in parts]
        except ValueError:
            raise FileFormatError(path, f"expected {columns} numbers, got {line!r}", n) from None
        if len(values) != columns:
            raise FileFormatError(path, f"expected {columns} numbers, got {len(values)}", n)
        rows.append(values)
    if not rows:
        raise FileFormatError(path, "no readings")
    return np.array(rows, dtype=float)
