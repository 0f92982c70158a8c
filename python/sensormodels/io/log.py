"""Reading a log of laser scans, whatever file it came from, into a
:class:`~sensormodels.scan.ScanLog`."""

from __future__ import annotations

from pathlib import Path

from .._validation import as_path
from ..errors import InvalidArgumentError
from ..scan import ScanLog

#: The options only a bag has.
BAG_OPTIONS = ("topic", "odometry_topic")


def read_log(path: str | Path, **options: object) -> ScanLog:
    """Read a log of laser scans: CARMEN (``.log``, ``.log.gz``, ``.clf``) or a ROS bag.

    ``options`` go to :func:`sensormodels.io.carmen.read_carmen` or
    :func:`sensormodels.io.bag.read_bag`.
    """
    path = as_path("path", path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: log not found")
    if path.is_dir() or path.suffix in (".bag", ".db3", ".mcap"):
        from .bag import read_bag

        return read_bag(path, **options)  # type: ignore[arg-type]
    given = [k for k in BAG_OPTIONS if k in options]
    if given:
        raise InvalidArgumentError(
            f"{given[0].replace('_', '-')}: {path} is a CARMEN log; only bags have topics"
        )
    from .carmen import read_carmen

    return read_carmen(path, **options)  # type: ignore[arg-type]
