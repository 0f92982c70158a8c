"""Learning sensor models from a fleet's logs on Dask: the EM of the beam model ([PR] Table
6.2) and of the likelihood field (Table 6.3) as a map-reduce of their sufficient statistics.

Every sum either EM takes adds across readings: the E-step's, and the beam M-step's passes
(sigma's truncation sums, lambda's score). So each log is read on a worker, its expected ranges
ray cast there (or its end points' distances looked up), and cut into chunks of whole blocks of
``BLOCK`` readings, which Dask keeps in the workers' memory; each pass of the EM maps over the
chunks, and their sums come back (a few numbers a chunk) to be added in order as exact pairs
(hi, lo). They are the sums of the single-machine fit of the same readings
(:func:`~sensormodels.models.beam.fit_beam_em`, pooled where a group holds several logs;
:func:`~sensormodels.models.likelihood_field.fit_likelihood_field_em`), so the fit is the same
to the bit however the chunks fall on the workers. A worker lost mid-fit loses its chunks, which
Dask makes again from their logs; a fit stopped and started again with the same ``checkpoint``
goes on from its last whole iteration and ends where the unbroken fit ends.

Without a client the same code runs in this process, and Dask is not needed.
"""

from __future__ import annotations

import functools
import json
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, presets
from ._validation import as_path, choice, count, of_type, real
from .errors import FileFormatError, InvalidArgumentError, SensorModelsError
from .fit import FitResult
from .grid import OccupancyGrid
from .io.files import atomic
from .models.beam import (
    SIGMA_LAWS,
    BeamParams,
    beam_fit_result,
    clean_readings,
    em_start,
    law_start,
)
from .models.likelihood_field import LikelihoodFieldParams, field_em, field_fit_result

#: Readings summed alone before their sums are added exactly: a log cut at multiples of it
#: sums to the same as the log in one piece.
BLOCK: int = _core.BEAM_EM_BLOCK

#: Readings a chunk (1,024 blocks, 4.2 M; 134 MB on its worker with the kept responsibilities):
#: a pass costs a chunk about 25 ms of one core here, ten times what Dask spends on a task
#: (2-3 ms measured on this 2-core machine: benchmarks/fleet.py); its sums are 20 numbers.
CHUNK = 1024 * BLOCK

#: The ways to group logs by name: each its own model, one model a map, one for all.
GROUPINGS = ("log", "map", "pooled")


@dataclass(frozen=True)
class FleetLog:
    """One log of the fleet: ``path`` (a local path or an fsspec URL: ``s3://``, ``file://``,
    ...); ``map``, the map_server yaml its readings are cast in (None: a map built from the
    log's own scans at its poses, 5 cm cells); ``reference``, for a raw log, a corrected log
    whose poses its scans take (:func:`sensormodels.scan.with_poses_of`); its ``group``."""

    path: str
    map: str | None = None
    reference: str | None = None
    group: str = ""


@dataclass(frozen=True)
class FleetFit:
    """The fit of each group: its ``FitResult`` (``groups``), its logs, its number of readings
    (beams, or end points for the likelihood field), and the logs that could not be read
    (``failed``: path -> why), skipped where ``on_error="skip"``."""

    groups: dict[str, FitResult[Any]]
    logs: dict[str, list[str]]
    readings: dict[str, int]
    failed: dict[str, str] = field(default_factory=dict)


def fleet_logs(
    logs: Sequence[str | Path | FleetLog],
    maps: str | Path | Sequence[str | Path | None] | Mapping[str, str | Path] | None = None,
    references: Mapping[str, str | Path] | None = None,
    group_by: str | Callable[[FleetLog], str] | Mapping[str, str] = "log",
) -> list[FleetLog]:
    """The logs as :class:`FleetLog`: ``maps`` one for all, one a log, or by log path;
    ``references`` by log path; ``group_by`` one of :data:`GROUPINGS`, a function of the log,
    or a mapping of log path to group name."""
    if isinstance(logs, (str, Path)) or not isinstance(logs, Sequence) or not logs:
        raise InvalidArgumentError("logs: expected a non-empty sequence of logs")
    bad = [x for x in logs if not isinstance(x, (str, Path, FleetLog))]
    if bad:
        raise InvalidArgumentError(f"logs: {bad[0]!r}; expected paths, URLs or FleetLogs")
    specs = [x if isinstance(x, FleetLog) else FleetLog(str(x)) for x in logs]
    if not (maps is None or isinstance(maps, (str, Path, Sequence, Mapping))):
        raise InvalidArgumentError(f"maps: {maps!r}; expected a map, a sequence or a mapping")
    if not (references is None or isinstance(references, Mapping)):
        raise InvalidArgumentError(f"references: {references!r}; expected a mapping or None")
    if isinstance(maps, (str, Path)):
        specs = [replace(s, map=s.map or str(maps)) for s in specs]
    elif isinstance(maps, Mapping):
        specs = [replace(s, map=s.map or _opt(maps.get(s.path))) for s in specs]
    elif maps is not None:
        if len(maps) != len(specs):
            raise InvalidArgumentError(f"maps: {len(maps)} maps for {len(specs)} logs")
        specs = [replace(s, map=s.map or _opt(m)) for s, m in zip(specs, maps, strict=True)]
    refs = references or {}
    specs = [replace(s, reference=s.reference or _opt(refs.get(s.path))) for s in specs]
    return [replace(s, group=s.group or _group(s, group_by)) for s in specs]


def _opt(value: str | Path | None) -> str | None:
    return None if value is None else str(value)


def _group(log: FleetLog, group_by: Any) -> str:
    if callable(group_by):
        return str(group_by(log))
    if isinstance(group_by, Mapping):
        if log.path not in group_by:
            raise InvalidArgumentError(f"group_by: no group for {log.path}")
        return str(group_by[log.path])
    way = choice("group_by", group_by, GROUPINGS)
    # A log without a map has its own, built from it: its own group.
    return {"log": log.path, "map": log.map or log.path, "pooled": "pooled"}[way]


def fit(
    logs: Sequence[str | Path | FleetLog],
    maps: Any = None,
    *,
    client: Any = None,
    group_by: str | Callable[[FleetLog], str] | Mapping[str, str] = "log",
    model: str = "beam",
    references: Mapping[str, str | Path] | None = None,
    on_error: str = "fail",
    checkpoint: str | Path | None = None,
    progress: Callable[[str, int, float], None] | None = None,
    chunk_readings: int = CHUNK,
    max_iterations: int = 500,
    tolerance: float = 1e-9,
    topic: str | None = None,
    start: Any = None,
    sigma_law: str = "constant",
) -> FleetFit:
    """Learn ``model`` (``"beam"`` or ``"likelihood_field"``) for each group of ``logs`` (see
    :func:`fleet_logs` for ``maps``, ``references`` and ``group_by``) on the Dask ``client``'s
    workers (None: in this process). ``on_error``: ``"fail"`` (a log that cannot be read
    fails the fit, naming it) or ``"skip"`` (it is left out and reported in ``failed``).
    ``checkpoint``: a JSON file written after every iteration, from which a fit started
    again goes on. ``progress(group, iteration, log-likelihood per reading)`` is called after
    each iteration. ``chunk_readings`` is rounded up to whole blocks; ``topic`` is the bags'
    LaserScan topic. ``start``: the parameters to start from (a ``BeamParams`` or
    ``LikelihoodFieldParams``, or a mapping of group name to one; a group's own max range is
    kept): a refit as logs arrive, from the last fit. ``sigma_law``: the beam model's law of
    sigma_hit, as :func:`~sensormodels.models.beam.fit_beam_em` takes it."""
    kind = choice("model", model, ("beam", "likelihood_field"))
    law = choice("sigma_law", sigma_law, SIGMA_LAWS)
    if kind != "beam" and law != "constant":
        raise InvalidArgumentError(f"sigma_law: {sigma_law!r} is the beam model's only")
    choice("on_error", on_error, ("fail", "skip"))
    chunk = -(-count("chunk_readings", chunk_readings) // BLOCK) * BLOCK
    _check_options(client, progress, checkpoint, tolerance, topic)
    specs = fleet_logs(logs, maps, references, group_by)
    runner = _Dask(client) if client is not None else _Local()
    prepared = runner.prepare(specs, kind, chunk, topic)
    failed = {p.spec.path: p.error for p in prepared if p.error}
    if failed and on_error == "fail":
        path, why = next(iter(failed.items()))
        raise FileFormatError(path, f"{why} (on_error='skip' leaves such logs out)")
    members = _members(specs, [p for p in prepared if not p.error], group_by == "log")
    saved = _Checkpoint(checkpoint, kind)
    results = {}
    options = (count("max_iterations", max_iterations, 0), float(tolerance))
    fitter: Callable[[_Run], FitResult[Any]] = _fit_beam if kind == "beam" else _fit_field
    for name, group in members.items():
        report = None if progress is None else functools.partial(progress, name)
        save = functools.partial(saved.save, name)
        first = _start(start, name, kind)
        run = _Run(runner, group, *options, saved.state(name, group), save, report, first, law)
        results[name] = fitter(run)
    return FleetFit(
        results,
        {k: [p.spec.path for p in g] for k, g in members.items()},
        {k: sum(p.readings for p in g) for k, g in members.items()},
        failed,
    )


def _check_options(client: Any, progress: Any, checkpoint: Any, tolerance: Any, topic: Any) -> None:
    """The options :func:`fit` hands on unread, checked before any work."""
    if client is not None and not all(hasattr(client, m) for m in ("submit", "map", "gather")):
        raise InvalidArgumentError(f"client: expected a Dask client, got {type(client).__name__}")
    if progress is not None and not callable(progress):
        raise InvalidArgumentError(f"progress: expected a function, got {type(progress).__name__}")
    if checkpoint is not None:
        as_path("checkpoint", checkpoint)
    if not real("tolerance", tolerance) >= 0:
        raise InvalidArgumentError(f"tolerance: {tolerance!r}; expected a number >= 0")
    of_type("topic", topic, str, "a topic name or None", optional=True)


def _start(start: Any, name: str, kind: str) -> Any:
    """The parameters ``name``'s fit starts from: ``start``'s for it, or None."""
    one = start.get(name) if isinstance(start, Mapping) else start
    want = BeamParams if kind == "beam" else LikelihoodFieldParams
    if one is not None and not isinstance(one, want):
        raise InvalidArgumentError(
            f"start: {type(one).__name__} for group {name!r}; expected {want.__name__}"
        )
    return one


def _members(
    specs: list[FleetLog], ok: list[_Prepared], by_log: bool
) -> dict[str, list[_Prepared]]:
    """The read logs by group, in the order the groups first appear; a group none of whose
    logs was read, or with no readings, is an error naming it (grouped by log, a skipped log's
    group is left out with it)."""
    read = {p.spec.path for p in ok}
    out: dict[str, list[_Prepared]] = {
        s.group: [] for s in specs if not (by_log and s.path not in read)
    }
    for p in ok:
        out[p.spec.group].append(p)
    for name, group in out.items():
        if sum(p.readings for p in group) == 0:
            why = "none of its logs could be read" if not group else "its logs have no readings"
            raise SensorModelsError(f"group {name!r}: {why}")
    return out


@dataclass
class _Prepared:
    """A log read and cut into chunks: their handles (Dask futures, or the chunks themselves),
    the number of readings, the laser's max range and the map's cell (the likelihood field's
    sigma floor is half of it); or why it could not be read."""

    spec: FleetLog
    chunks: list[Any] = field(default_factory=list)
    readings: int = 0
    max_range: float = 0.0
    resolution: float = 0.0
    error: str = ""


def _local(path: str, folder: Path) -> Path:
    """A local path for ``path``: itself, or an fsspec URL's file copied into ``folder`` under
    its own name (the readers go by the name's suffix)."""
    if "://" not in path or path.startswith("file://"):
        return Path(path.removeprefix("file://"))
    import fsspec

    out = folder / Path(path.split("://", 1)[1]).name
    with fsspec.open(path, "rb") as src, open(out, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return out


def _log_and_map(spec: FleetLog, folder: Path, topic: str | None) -> tuple[Any, OccupancyGrid]:
    """The log with its reference poses, and its map (read, or built from the log)."""
    from .io.log import read_log
    from .mapping import build_map
    from .scan import with_poses_of

    options = {"topic": topic} if topic else {}
    log = read_log(_local(spec.path, folder), **options)
    if spec.reference:
        log = with_poses_of(log, read_log(_local(spec.reference, folder)))
    if spec.map is None:
        return log, build_map(log).grid
    yaml_path = _local(spec.map, folder)
    if "://" in spec.map and not spec.map.startswith("file://"):
        import yaml

        image = yaml.safe_load(yaml_path.read_text())["image"]
        _local(spec.map.rsplit("/", 1)[0] + "/" + image, folder)
    return log, OccupancyGrid.from_yaml(yaml_path)


def _prepare(
    spec: FleetLog, kind: str, chunk: int, topic: str | None
) -> tuple[_Prepared, list[Any]]:
    """On a worker: the log read, its readings (the beam model's, with z* ray cast, cleaned as
    the single-machine fit cleans them) or end-point distances, cut into chunks of ``chunk``
    readings. A log that cannot be read gives its error, not an exception: the other logs are
    still read, and ``on_error`` decides."""
    from .learning import beam_data, end_point_distances

    try:
        with tempfile.TemporaryDirectory() as folder:
            log, grid = _log_and_map(spec, Path(folder), topic)
        if kind == "beam":
            data = beam_data(log, grid)
            z, z_exp, r, _ = clean_readings(data.z, data.z_exp, log.range_max)
            pieces: list[Any] = [
                _core.BeamEmChunk(z[a : a + chunk], z_exp[a : a + chunk], r)
                for a in range(0, len(z), chunk)
            ]
        else:
            big = presets.NAV2["laser_likelihood_max_dist"]
            d = np.minimum(end_point_distances(log, grid, max_distance=big), big)
            pieces = [np.ascontiguousarray(d[a : a + chunk]) for a in range(0, len(d), chunk)]
    except (SensorModelsError, OSError, ValueError) as exc:
        return _Prepared(spec, error=str(exc).removeprefix(f"{spec.path}: ")), []
    n = sum(len(p) for p in pieces)
    return _Prepared(spec, [], n, float(log.range_max), float(grid.resolution)), pieces


def _call(chunk: Any, method: str, args: tuple[Any, ...]) -> list[float]:
    """One chunk's sums of one pass: a beam chunk's ``method`` at the parameters ``args[0]``
    (their values: the core's parameters do not pickle), or the field's E-step."""
    if method == "field":
        return list(_core.field_em_expectation(chunk, *args))
    params = _core.BeamParams(*args[0])
    return list(getattr(chunk, method)(params, *args[1:]))


class _Local:
    """The fleet's work in this process."""

    def prepare(
        self, specs: list[FleetLog], kind: str, chunk: int, topic: str | None
    ) -> list[_Prepared]:
        out = []
        for spec in specs:
            meta, pieces = _prepare(spec, kind, chunk, topic)
            meta.chunks = pieces
            out.append(meta)
        return out

    def sums(self, chunks: list[Any], method: str, *args: Any) -> list[list[float]]:
        return [_call(c, method, args) for c in chunks]


class _Dask:
    """The fleet's work on a Dask client's workers: each log read by one task, its chunks
    split off as tasks of their own (so that Dask can place and, when a worker is lost,
    remake each) and spread over the workers; every pass one task a worker, over the chunks it
    holds (one a chunk would cost the scheduler 2-3 ms a chunk a pass here: at a fleet's
    millions of chunks, more than the work)."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self.placed: dict[str | None, list[int]] = {}
        self.placed_for = 0  # the id of the chunk list placed

    def prepare(
        self, specs: list[FleetLog], kind: str, chunk: int, topic: str | None
    ) -> list[_Prepared]:
        import operator

        client = self.client
        logs = client.map(_prepare, specs, kind=kind, chunk=chunk, topic=topic, pure=False)
        out = client.gather(client.map(operator.itemgetter(0), logs))
        for meta, log in zip(out, logs, strict=True):
            n = -(-meta.readings // chunk) if not meta.error else 0
            pieces = client.map(_piece, [log] * n, range(n), pure=False)
            meta.chunks = pieces
        client.rebalance([c for meta in out for c in meta.chunks])
        return out

    def sums(self, chunks: list[Any], method: str, *args: Any) -> list[list[float]]:
        if method in ("expectation", "field") or self.placed_for != id(chunks):
            # Where the chunks are, asked again at each E-step (a lost worker's are elsewhere).
            self.placed, self.placed_for = {}, id(chunks)
            holders = self.client.who_has(chunks)
            for k, c in enumerate(chunks):
                self.placed.setdefault((holders.get(c.key) or [None])[0], []).append(k)
        tasks = [
            self.client.submit(
                _call_many,
                [chunks[k] for k in ks],
                method,
                args,
                pure=False,
                workers=None if worker is None else [worker],
                allow_other_workers=True,
            )
            for worker, ks in self.placed.items()
        ]
        out: list[list[float]] = [[] for _ in chunks]
        for ks, sums in zip(self.placed.values(), self.client.gather(tasks), strict=True):
            for k, v in zip(ks, sums, strict=True):
                out[k] = v
        return out


def _call_many(chunks: list[Any], method: str, args: tuple[Any, ...]) -> list[list[float]]:
    return [_call(c, method, args) for c in chunks]


def _piece(log: tuple[_Prepared, list[Any]], k: int) -> Any:
    return log[1][k]


class _BeamSource:
    """The sums of a group's chunks for the core's EM (``_core.beam_em_with``): each method
    returns one sequence of sums a chunk, in the chunks' order, which the core adds."""

    def __init__(self, runner: _Local | _Dask, chunks: list[Any]) -> None:
        self.runner, self.chunks = runner, chunks

    def expectation(self, params: Any) -> list[list[float]]:
        return self.runner.sums(self.chunks, "expectation", params.values())

    def hit_mass(self, params: Any, sigma: float) -> list[list[float]]:
        return self.runner.sums(self.chunks, "hit_mass", params.values(), sigma)

    def lambda_sums(self, params: Any, l: float) -> list[list[float]]:  # noqa: E741 (lambda)
        return self.runner.sums(self.chunks, "lambda_sums", params.values(), l)

    def hit_law(self, params: Any, sigma: float, slope: float) -> list[list[float]]:
        return self.runner.sums(self.chunks, "hit_law", params.values(), sigma, slope)


@dataclass
class _State:
    """Where a group's EM stands after a whole iteration: the parameters (their values), the
    trace, the iterations run and whether it converged (None: not begun)."""

    params: list[Any] | None = None
    trace: list[float] = field(default_factory=list)
    iterations: int = 0
    converged: bool = False


@dataclass
class _Run:
    """One group's fit: where its chunks are summed, its logs, the EM's options, where it
    stands, and who is told after each iteration (the checkpoint, the progress report)."""

    runner: _Local | _Dask
    group: list[_Prepared]
    max_iterations: int
    tolerance: float
    state: _State
    save: Callable[[_State], None]
    report: Callable[[int, float], None] | None
    start: Any = None
    sigma_law: str = "constant"

    @property
    def chunks(self) -> list[Any]:
        return [c for p in self.group for c in p.chunks]

    @property
    def readings(self) -> int:
        return sum(p.readings for p in self.group)

    @property
    def max_range(self) -> float:
        return max(p.max_range for p in self.group)

    def after(self, state: _State) -> None:
        self.state = state
        self.save(state)
        if self.report:
            self.report(state.iterations, state.trace[-1])


def _fit_beam(run: _Run) -> FitResult[BeamParams]:
    """The beam EM of a group (its logs pooled), one iteration a call of the core's EM, each
    from the last: the iterations of one call of it (the same steps, one E-step more each)."""
    source = _BeamSource(run.runner, run.chunks)
    saved, first = run.state.params, law_start(run.start or em_start(run.max_range), run.sigma_law)
    params = _core.BeamParams(*saved) if saved else replace(first, max_range=run.max_range).core
    steps = 0 if run.max_iterations == 0 else 1
    while run.state.params is None or not (
        run.state.converged or run.state.iterations >= run.max_iterations
    ):
        params, done, converged, trace = _core.beam_em_with(
            source, run.readings, params, steps, run.tolerance, True
        )
        old = run.state
        run.after(
            _State(
                list(params.values()),
                (old.trace or trace[:1]) + trace[1:],
                old.iterations + done,
                converged,
            )
        )
    state = run.state
    return beam_fit_result(
        BeamParams._from_core(params), state.converged, state.iterations, state.trace
    )


def _fit_field(run: _Run) -> FitResult[LikelihoodFieldParams]:
    """The likelihood field's EM of a group, sigma held at least half the finest map cell (as
    the single-machine fit of :func:`sensormodels.learning.fit_laser`)."""
    chunks = run.chunks
    big = presets.NAV2["laser_likelihood_max_dist"]
    min_sigma = min(p.resolution for p in run.group) / 2

    def expectation(w_hit: float, sigma: float) -> list[list[float]]:
        return run.runner.sums(chunks, "field", big, w_hit, sigma)

    def after(w_hit: float, sigma: float, trace: list[float], converged: bool) -> None:
        run.after(_State([w_hit, sigma], list(trace), len(trace), converged))

    saved, start = run.state, None
    if saved.params is not None:
        start = (float(saved.params[0]), float(saved.params[1]), saved.trace, saved.converged)
    elif run.start is not None:
        start = (run.start.z_hit, run.start.sigma_hit, [], False)
    fitted = field_em(
        expectation,
        run.readings,
        big,
        max_iterations=run.max_iterations,
        tolerance=run.tolerance,
        min_sigma=min_sigma,
        start=start,
        after=after,
    )
    return field_fit_result(fitted, run.max_range, big, min_sigma)


class _Checkpoint:
    """A fit's state after every iteration, in a JSON file written whole each time: a group
    whose logs and readings are those saved goes on from its saved state; a file of another
    fit is an error naming it."""

    def __init__(self, path: str | Path | None, kind: str) -> None:
        self.path, self.kind = (None if path is None else Path(path)), kind
        self.groups: dict[str, dict[str, Any]] = {}
        # Each group's logs and readings, which its saved state must have been fitted on.
        self.identity: dict[str, dict[str, Any]] = {}
        if self.path is not None and self.path.exists():
            try:
                saved = json.loads(self.path.read_text())
                self.groups, model = dict(saved["groups"]), saved["model"]
            except (ValueError, KeyError, TypeError) as exc:
                raise FileFormatError(self.path, f"not a fleet checkpoint ({exc})") from None
            if model != kind:
                raise FileFormatError(self.path, f"a checkpoint of a {model} fit")

    def state(self, name: str, group: list[_Prepared]) -> _State:
        identity = {
            "logs": [p.spec.path for p in group],
            "readings": sum(p.readings for p in group),
        }
        self.identity[name] = identity
        saved = self.groups.get(name)
        if saved is None:
            return _State()
        if {k: saved.get(k) for k in identity} != identity:
            raise FileFormatError(
                str(self.path),
                f"group {name!r} was saved with other logs or readings "
                f"({saved.get('logs')}, {saved.get('readings')} readings)",
            )
        return _State(saved["params"], saved["trace"], saved["iterations"], saved["converged"])

    def save(self, name: str, state: _State) -> None:
        if self.path is None:
            return
        self.groups[name] = {**self.identity[name], **vars(state)}
        with atomic(self.path) as tmp:
            tmp.write_text(json.dumps({"model": self.kind, "groups": self.groups}))
