"""CARMEN logs (plain or gzip): FLASER, RLASER, ROBOTLASER1/2, ODOM and PARAM records.

Record layouts (CARMEN's logger):

- ``FLASER n r1 .. rn x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp``
  (``RLASER`` the same for the rear laser). No field of view is given: it is inferred as 180 deg
  from -90 deg, with ``n`` beams at ``pi / n`` (180, 360 beams) or ``pi / (n - 1)`` (181, 361:
  both ends included); pass ``field_of_view`` to override.
- ``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r1 .. rn
  m e1 .. em laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety
  side_safety turn_axis ipc_timestamp hostname logger_timestamp``.
- ``ODOM x y theta tv rv accel ipc_timestamp hostname logger_timestamp``: the velocities tv, rv
  are read too (``ScanLog.velocities``; the corrected logs write 0 there).
- ``PARAM name value ...``: ``robot_frontlaser_offset`` / ``robot_rearlaser_offset`` give the
  laser's forward offset on the robot (a FLASER's pose fields already include it).

A FLASER's ``x y theta`` is the laser's pose, ``odom_x odom_y odom_theta`` the robot's. Where
the two hold the laser at one place on the robot in every record, the log's poses are the
robot's and its ``sensor_pose`` that place (:func:`_on_the_robot`; as ROBOTLASER1's laser and
robot poses are read); else, and in the corrected logs (which write the laser's pose in both),
the laser's poses with the mount of :func:`_mount`.

Lasers report "no return" as a magic reading (SICK LMS: 81.83 or 81.91 m; some logs cap at
50.0 m). Readings at or above that code become +inf (REP-117). By default the code is the most
frequent reading of 20 m or more (it must occur at least 10 times); ``no_return_range`` sets it.
Codes jitter (51.14 beside 51.15, 50.0 beside 51.15, 81.83 beside 81.91): with the code
inferred, readings within 2 m of it that repeat one value far more often than the readings
around them are codes too (:func:`jittered_codes`), mapped to +inf and counted in the notes.

"Corrected" logs (the Radish / Freiburg ones in ``data/``) keep the SLAM-corrected pose in the
FLASER pose fields; the ODOM just before a FLASER holds the odometry-propagated pose, and an ODOM
right after it re-anchors odometry at the corrected pose. That anchor is recognised by its pose,
equal to the FLASER's: its timestamp is 0 in most records but not all (69 of the 910 anchors of
the Intel log carry garbage such as 1.08499e-42 or 81.83). The raw odometry motion into scan t
runs from the anchor after scan t-1 to the ODOM just before scan t. Where a log has no anchors,
the motion runs between the ODOMs just before consecutive scans.
Records are taken in file order (timestamps are neither monotonic nor unique in these logs).
"""

from __future__ import annotations

import gzip
import zlib
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, InvalidArgumentError
from ..geometry import relative
from ..scan import ScanLog
from .files import as_file_error

LASER_MESSAGES = ("FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2")
#: Minimum number of repetitions for a reading to be taken as the no-return code.
NO_RETURN_MIN_COUNT = 10
NO_RETURN_MIN_RANGE = 20.0
#: How far (m) beside the no-return code a jittered code may lie, and how many times as frequent
#: as its neighbouring readings it must be (:func:`jittered_codes`).
NO_RETURN_JITTER = 2.0
NO_RETURN_SPIKE = 5


def _lines(path: Path) -> Iterator[tuple[int, list[str]]]:
    opener = gzip.open if path.suffix == ".gz" else open
    number = 0
    try:
        with opener(path, "rt", errors="replace") as f:
            for number, line in enumerate(f, start=1):
                fields = line.split()
                if fields and not fields[0].startswith("#"):
                    yield number, fields
    except (OSError, EOFError, zlib.error) as exc:  # zlib: a corrupt gzip stream
        raise FileFormatError(path, f"cannot read after line {number} ({exc})") from None


def _floats(path: Path, number: int, fields: list[str], what: str) -> np.ndarray:
    try:
        return np.array(fields, dtype=np.float64)
    except ValueError:
        raise FileFormatError(path, f"{what}: expected numbers, got {fields}", number) from None


def _need(path: Path, number: int, fields: list[str], count: int, what: str) -> None:
    if len(fields) < count:
        raise FileFormatError(
            path,
            f"{fields[0]} record{what} needs at least {count} fields, got {len(fields)}",
            number,
        )


class _Laser:
    """One parsed laser record."""

    def __init__(
        self,
        ranges: np.ndarray,
        pose: np.ndarray,
        stamp: float,
        mount: np.ndarray | None = None,
        geometry: tuple[float, float] | None = None,
        max_range: float | None = None,
        robot: np.ndarray | None = None,
    ) -> None:
        self.ranges, self.pose, self.stamp = ranges, pose, stamp
        self.mount, self.geometry, self.max_range = mount, geometry, max_range
        self.robot = robot  # a FLASER's robot pose fields (its pose: the laser's)


def _count(path: Path, number: int, text: str, what: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:  # a negative count read the poses from the wrong fields
        raise FileFormatError(path, f"{what} {text!r}: expected an integer >= 0", number)
    return n


def _parse_flaser(path: Path, number: int, f: list[str]) -> _Laser:
    _need(path, number, f, 2, "")
    n = _count(path, number, f[1], "beam count")
    _need(path, number, f, 2 + n + 7, f" with {n} readings")
    values = _floats(path, number, f[2 : 2 + n + 7], f[0])
    return _Laser(values[:n], values[n : n + 3], float(values[n + 6]), robot=values[n + 3 : n + 6])


def _parse_robotlaser(path: Path, number: int, f: list[str]) -> _Laser:
    _need(path, number, f, 9, "")
    head = _floats(path, number, f[2:6], f[0])
    n = _count(path, number, f[8], "beam count")
    _need(path, number, f, 9 + n + 1, f" with {n} readings")
    m = _count(path, number, f[9 + n], "remission count")
    tail_start = 10 + n + m
    _need(path, number, f, tail_start + 12, f" with {n} readings and {m} remissions")
    ranges = _floats(path, number, f[9 : 9 + n], f[0])
    tail = _floats(path, number, f[tail_start : tail_start + 12], f[0])
    laser, robot = tail[0:3], tail[3:6]
    c, s = np.cos(robot[2]), np.sin(robot[2])
    d = laser[:2] - robot[:2]
    mount = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], laser[2] - robot[2]])
    start, fov, resolution = head[0], head[1], head[2]
    increment = resolution if n < 2 else fov / (n - 1)
    return _Laser(
        ranges, robot, float(tail[11]), mount, (float(start), float(increment)), float(head[3])
    )


def infer_geometry(beams: int, field_of_view: float = np.pi) -> tuple[float, float]:
    """(angle_min, angle_increment) of a FLASER scan of ``beams`` beams over ``field_of_view``.

    An odd beam count includes both ends (181 beams = 1 deg), an even one does not (180 = 1 deg).
    """
    if beams < 2:
        return (-field_of_view / 2, 0.0)
    increment = field_of_view / (beams - 1) if beams % 2 else field_of_view / beams
    return (-field_of_view / 2, increment)


def infer_no_return_code(ranges: np.ndarray) -> float | None:
    """The most frequent reading of at least 20 m, if it repeats 10 times or more."""
    long = ranges[np.isfinite(ranges) & (ranges >= NO_RETURN_MIN_RANGE)]
    if long.size == 0:
        return None
    values, counts = np.unique(long, return_counts=True)
    best = int(np.argmax(counts))
    return float(values[best]) if counts[best] >= NO_RETURN_MIN_COUNT else None


def jittered_codes(ranges: np.ndarray, code: float) -> list[float]:
    """Readings beside the no-return ``code`` that are codes too (a laser's code with jitter:
    51.14 beside 51.15, 50.0 beside 51.15, 81.83 beside 81.91): within
    :data:`NO_RETURN_JITTER` m of it, repeated :data:`NO_RETURN_MIN_COUNT` times or more, and
    a spike, :data:`NO_RETURN_SPIKE` times as frequent as each reading within 2 cm of it (the
    code aside): a wall far away spreads its readings over neighbouring centimetres with the
    laser's noise, a code repeats one value."""
    near = ranges[np.isfinite(ranges) & (np.abs(ranges - code) <= NO_RETURN_JITTER + 0.05)]
    values, counts = np.unique(near, return_counts=True)
    out = []
    for v, c in zip(values, counts, strict=True):
        if v == code or c < NO_RETURN_MIN_COUNT or abs(v - code) > NO_RETURN_JITTER:
            continue
        around = (np.abs(values - v) <= 0.025) & (values != v) & (values != code)
        if c >= NO_RETURN_SPIKE * max(int(counts[around].max(initial=0)), 1):
            out.append(float(v))
    return out


class _Records:
    """The records of a log as they are read: laser scans by kind with the odometry (start,
    end) of each and the velocities (tv, rv) of the last ODOM before it, PARAMs, and counts of
    what is skipped. An ``ODOM`` equal to the pose of the
    laser record just before it re-anchors that laser's odometry (the corrected logs)."""

    def __init__(self) -> None:
        self.lasers: dict[str, list[_Laser]] = {m: [] for m in LASER_MESSAGES}
        # Per laser record: its odometry (start, end) and the velocities last reported.
        self.odom: dict[str, list[tuple[np.ndarray, ...]]] = {m: [] for m in LASER_MESSAGES}
        self.anchor: dict[str, np.ndarray] = {}
        self.params: dict[str, str] = {}
        self.skipped: Counter[str] = Counter()
        self.last_odom = np.full(3, np.nan)
        self.last_velocity = np.full(2, np.nan)  # ODOM's tv, rv
        self.anchors = 0
        self.after_laser: tuple[str, np.ndarray] | None = None  # the laser just read, its pose

    def add(self, path: Path, number: int, f: list[str]) -> None:
        """Take one record (the fields of line ``number``)."""
        kind = f[0]
        if kind == "ODOM":
            _need(path, number, f, 8, "")
            values = _floats(path, number, f[1:8], kind)
            self.last_odom = values[:3]
            after = self.after_laser
            if after is not None and np.array_equal(self.last_odom, after[1]):
                self.anchor[after[0]] = self.last_odom  # re-anchored at the corrected pose
                self.anchors += 1
            else:  # an anchor repeats the pose, not a reading of the velocities
                self.last_velocity = values[3:5]
            self.after_laser = None
        elif kind in LASER_MESSAGES:
            parse = _parse_flaser if kind in ("FLASER", "RLASER") else _parse_robotlaser
            record = parse(path, number, f)
            self.lasers[kind].append(record)
            start = self.anchor.get(kind, np.full(3, np.nan))
            self.odom[kind].append((start, self.last_odom, self.last_velocity))
            self.anchor[kind] = self.last_odom  # replaced if an anchoring ODOM follows
            self.after_laser = (kind, record.pose)
        elif kind == "PARAM":
            _need(path, number, f, 3, "")
            self.params[f[1]] = f[2]
        else:
            self.skipped[kind] += 1


def read_carmen(
    path: str | Path,
    message: str | None = None,
    field_of_view: float | None = None,
    no_return_range: float | None = None,
    laser_offset: float | None = None,
) -> ScanLog:
    """Read the laser scans, poses and raw odometry of a CARMEN log.

    Parameters
    ----------
    path : path of a ``.log``, ``.clf`` or ``.gz`` file.
    message : which laser records to read; default ROBOTLASER1 (it states its field of view and
        laser pose) if present, else FLASER.
    field_of_view : radians, for FLASER / RLASER (default pi).
    no_return_range : readings at or above it become +inf; default inferred (module docs).
    laser_offset : forward mounting offset, metres. Default for FLASER the place its laser and
        robot pose fields hold the laser at (``_on_the_robot``), else 0 (its laser pose fields
        have the PARAM ``robot_frontlaser_offset`` applied; see ``_mount``); given, the laser's
        poses with this mount. For RLASER the PARAM ``robot_rearlaser_offset``, facing
        backwards.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: CARMEN log not found")
    if message is not None and message not in LASER_MESSAGES:
        raise InvalidArgumentError(f"message: {message!r}; expected one of {LASER_MESSAGES}")
    records = _Records()
    for number, f in _lines(path):
        records.add(path, number, f)
    lasers, odom, skipped = records.lasers, records.odom, records.skipped
    params, anchors = records.params, records.anchors
    chosen = message or next((m for m in ("ROBOTLASER1", "FLASER") if lasers[m]), None)
    for m in LASER_MESSAGES:
        if m != chosen and lasers[m]:
            skipped[m] += len(lasers[m])
    if chosen is None or not lasers[chosen]:
        raise FileFormatError(path, f"no {chosen or 'ROBOTLASER1 or FLASER'} records")
    return _assemble(
        path,
        chosen,
        lasers[chosen],
        odom[chosen],
        params,
        dict(skipped),
        anchors,
        field_of_view,
        no_return_range,
        laser_offset,
    )


def _readings(path: Path, message: str, records: list[_Laser]) -> np.ndarray:
    """The records' ranges (M, K); an error where there is not one reading."""
    ranges = np.stack([r.ranges for r in records])
    if ranges.shape[1] == 0 or np.isnan(ranges).all():
        raise FileFormatError(
            path, f"{message}: no reading in {len(records)} records (all NaN or zero beams)"
        )
    return ranges


def _assemble(
    path: Path,
    message: str,
    records: list[_Laser],
    odom: list[tuple[np.ndarray, ...]],
    params: dict[str, str],
    skipped: dict[str, int],
    anchors: int,
    field_of_view: float | None,
    no_return_range: float | None,
    laser_offset: float | None,
) -> ScanLog:
    beams = records[0].ranges.shape[0]
    if any(r.ranges.shape[0] != beams for r in records):
        kept = [i for i, r in enumerate(records) if r.ranges.shape[0] == beams]
        skipped[f"{message} with a beam count other than {beams}"] = len(records) - len(kept)
        records, odom = [records[i] for i in kept], [odom[i] for i in kept]
    ranges = _readings(path, message, records)
    range_max, notes = _mark_no_returns(ranges, no_return_range, records[0].max_range)
    if records[0].geometry is not None:
        angle_min, increment = records[0].geometry
    else:
        angle_min, increment = infer_geometry(
            beams, np.pi if field_of_view is None else field_of_view
        )
    poses = np.stack([r.pose for r in records])
    mount = (
        records[0].mount if records[0].mount is not None else _mount(message, params, laser_offset)
    )
    if message == "FLASER" and laser_offset is None:
        poses, mount = _on_the_robot(records, poses, mount)
    return as_file_error(
        path,
        lambda: ScanLog(
            ranges=ranges,
            angle_min=angle_min,
            angle_increment=increment,
            range_min=0.0,
            range_max=range_max,
            stamps=np.array([r.stamp for r in records]),
            poses=poses,
            odometry_start=np.stack([o[0] for o in odom]),
            odometry_end=np.stack([o[1] for o in odom]),
            velocities=np.stack([o[2] for o in odom]),
            sensor_pose=mount,
            pose_kind="corrected" if anchors and anchors >= len(records) // 2 else "odometry",
            source=str(path),
            skipped=skipped,
            notes=tuple(notes),
        ),
    )


def _mark_no_returns(
    ranges: np.ndarray, no_return_range: float | None, record_max: float | None
) -> tuple[float, list[str]]:
    """Readings at the no-return code (given, else inferred, else the records' own max range)
    set to +inf in place; range_max, and the notes saying what was mapped."""
    code = no_return_range if no_return_range is not None else infer_no_return_code(ranges)
    if code is None and record_max is not None:
        code = record_max
    if code is None:
        top = float(np.nextafter(np.nanmax(ranges), np.inf))
        return top, ["no no-return code found; range_max is just above the longest reading"]
    ranges[ranges >= code] = np.inf
    notes = [f"readings >= {code} m mapped to +inf (no return)"]
    jitter = [] if no_return_range is not None else jittered_codes(ranges, code)
    for v in jitter:
        hits = int((ranges == v).sum())
        ranges[ranges == v] = np.inf
        notes.append(f"{hits} readings of {v} m mapped to +inf (no-return code beside {code})")
    return float(code), notes


def _on_the_robot(
    records: list[_Laser], poses: np.ndarray, mount: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A FLASER log's robot poses and the laser's mount on the robot, where its records' robot
    pose fields hold the laser at one place on the robot (to 1 mm / 1 mrad): as ROBOTLASER1's
    are read. The raw Freiburg 079 log's hold it 4 cm behind (its PARAM
    robot_frontlaser_offset -0.04), and the benchmark's relations are motions of that robot
    pose: scored so, the matcher's median error on FR079's local relations is 2.10 cm, 2.37 as
    motions of the laser. Otherwise (the corrected logs write the laser's pose in both fields;
    fields of zeros) the laser's poses and ``mount``, as before."""
    robots = np.stack([r.robot if r.robot is not None else np.full(3, np.nan) for r in records])
    if not (np.isfinite(robots).all() and np.isfinite(poses).all()):
        return poses, mount
    mounts = relative(robots, poses)
    held = np.round(np.median(mounts, axis=0), 6)  # the fields' six decimals
    rigid = np.abs(mounts - held).max(axis=0) <= 1e-3
    if not rigid.all() or np.abs(held).max() <= 1e-9:
        return poses, mount
    return robots, held


def _mount(message: str, params: dict[str, str], laser_offset: float | None) -> np.ndarray:
    """The mounting pose of a FLASER / RLASER laser. A FLASER's pose fields are the laser's
    own pose, so its default mount is the identity: the log's PARAM robot_frontlaser_offset is
    already in them. Measured on Freiburg 079 (PARAM offset 0.04 m): matching scans against a
    map of the log's other scans puts the robot 5.1 cm ahead of its reference pose with the
    offset applied as a mount, 1.2 cm without. RLASER keeps the offset and the half turn (no
    log here to check it against)."""
    rear = message == "RLASER"
    key = "robot_rearlaser_offset" if rear else "robot_frontlaser_offset"
    if rear:
        offset = laser_offset if laser_offset is not None else float(params.get(key, 0.0))
        return np.array([-offset, 0.0, np.pi])
    return np.array([laser_offset or 0.0, 0.0, 0.0])
