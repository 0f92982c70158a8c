"""What the docs scripts share: the repository root, the corrected logs they report on (Intel
embedded in ``data/``, Freiburg 079 from ``../shared/data`` when present), where pictures go, and
the machine description of the benchmarks."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The shared data collection beside the repository (absent on a fresh clone).
SHARED = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT / "benchmarks"))
from _machine import machine  # noqa: E402

LOGS = {
    "Intel": ROOT / "data" / "carmen" / "intel-corrected.log.gz",
    "FR079": SHARED / "carmen" / "freiburg-079-corrected.log.gz",
}
IMG = ROOT / "docs" / "img"

__all__ = ["IMG", "LOGS", "ROOT", "SHARED", "machine"]
