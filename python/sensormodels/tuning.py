"""Learning a robot's laser and motion models from a recording without ground-truth poses
(``sensormodels tune``): an EM over the trajectory.

Each round localizes the recording on the map with the current models, at the scans where nav2
would update (:func:`nav2_steps`), and learns the models again on the poses it tracked: the
laser model by its EM ([PR] Tables 6.2, 6.3), the odometry's alphas by maximum likelihood ([PR]
Table 5.5). It stops when no learned number moves by more than ``tolerance`` (relative) between
rounds, or when a round tracks the robot confidently on under :data:`KEPT` of the best round's
share (:func:`lost`: that round is dropped, the models of the one before are kept).

How it avoids fitting its own errors:

- the poses are the filter's estimates moved to the mode of a fixed likelihood field (sigma
  0.05 m, :func:`sensormodels.matching.refiner`): the scan matched to the map, not the model
  being learned choosing its own poses;
- the recording is localized twice, forward and backward in time (:func:`track`), and a scan
  where both passes are confident but at different places is not used: one pass alone can be
  lost at a place that looks like the right one (a corridor seen facing the other way) and
  confident there; a pass has settled only on a run of confident scans without a jump (a step
  the odometry never made);
- only confident scans are learned on: the matched pose within 0.1 m and 0.05 rad of the
  cloud's mean (filter and matcher agree), the cloud one place (its largest position sd under
  0.5 m), and half the scan's end points within 0.1 m of a wall at the matched pose (the scan
  fits the map there). Nothing asks the cloud's heading to be narrow: after a turn on the spot it
  is wide by the motion noise, and leaving those steps out would leave out what alpha1 and
  alpha4 are learned from; before the filter has settled (the first of :data:`SETTLED`
  consecutive confident scans: a global start) nothing is used;
- the laser model is fitted on every other confident scan and scored on the rest (the held-out
  log-likelihood per beam each round reports);
- the alphas are learned on the steps whose both ends fit the map (the last test above), from
  where the filter has settled on, whether or not the filter was confident there: its confidence
  depends on the motion noise being learned (a cloud too narrow for a sharp turn lags behind
  it), so selecting by it leaves out the steps that widen the alphas (on the Intel log from a
  global start, alpha2 and alpha4 ended 28 % and 20 % lower on the confident steps). The steps
  where the matcher found a wrong place all the same are the outliers of the alphas' fit
  (:meth:`OdometryMotionModel.fit`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import presets
from .errors import InvalidArgumentError
from .geometry import compose, end_points, inverse, relative, wrap_angle
from .grid import OccupancyGrid
from .io.amcl import read_amcl, settings_for
from .learning import beam_data, fit_laser, motion_steps, update_scans
from .localization import KLDSampling, MonteCarloLocalization
from .matching import refined, refiner
from .models.beam import BeamParams
from .models.likelihood_field import LikelihoodFieldParams
from .models.motion_odometry import OdometryMotionModel
from .raycast import distance_transform
from .scan import BeamClass, ScanLog

#: A confident scan: the cloud's largest position sd (m), the matched pose's distance from the
#: cloud's mean (m, rad), and the share of end points within the last distance (m) of a wall.
CONFIDENT = (0.5, 0.1, 0.05, 0.5, 0.1)

#: A jump: a step whose tracked poses differ from the odometry's motion by more than this
#: (m, rad); two of nav2's update steps, never odometry noise.
JUMP = (0.5, 0.5)

#: A later round is kept only while it tracks at least this share of the best round's
#: confident steps: one that tracks less with the models learned has been lost part of the way
#: (FR079's first half: round 2 47 % against round 1's 84 %, its alphas 6x off), and what it
#: learns there is its own error. Rounds that hold the robot stay within 0.88 of each other
#: on the corrected Intel log.
KEPT = 0.75

#: Consecutive confident scans from which a filter has settled (about 10 m of a nav2 log).
SETTLED = 20

#: What a pass of :func:`track` gives for each scan: the pose (M, 3), confident, fits the map.
Pass = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class TuneRound:
    """One round: the models learned from it, their held-out log-likelihood per beam, and the
    share of the steps it tracked confidently."""

    laser: BeamParams | LikelihoodFieldParams
    motion: OdometryMotionModel
    held_out_log_likelihood_per_beam: float
    tracked_share: float


@dataclass(frozen=True)
class Tuning:
    """The rounds, and the last round's tracked log (poses of kind ``tracked``) with its
    confident scans and, for each of its scans, the index of the scan of the recording tuned."""

    rounds: list[TuneRound]
    tracked: ScanLog
    confident: np.ndarray
    scans: np.ndarray

    @property
    def laser(self) -> BeamParams | LikelihoodFieldParams:
        return self.rounds[-1].laser

    @property
    def motion(self) -> OdometryMotionModel:
        return self.rounds[-1].motion


def nav2_steps(log: ScanLog) -> ScanLog:
    """The first scan and the scans where nav2 would update (:func:`motion_steps`), each with
    the odometry since the one before it."""
    if log.odometry_end is None:
        raise InvalidArgumentError(
            f"{log.source}: no odometry (no Odometry topic, no odom -> base in /tf); "
            "tune learns the motion model from it"
        )
    _, end, motion = motion_steps(log)
    if end.size == 0:
        raise InvalidArgumentError(f"{log.source}: the odometry never moves a nav2 step")
    steps = log.select(update_scans(log))
    # Each step's odometry starts where its composed motion leads back from its end: a log
    # whose odometry is re-anchored at every scan (the corrected CARMEN logs re-anchor it at
    # the corrected pose) has no one frame to take the start's reading from, and taking it
    # across an anchor would carry the correction into the odometry.
    begin = compose(log.odometry_end[end], inverse(motion))
    return replace(steps, odometry_start=np.vstack([np.full((1, 3), np.nan), begin]))


def _filter(
    log: ScanLog, grid: OccupancyGrid, laser: Any, motion: OdometryMotionModel | None, rng: int
) -> MonteCarloLocalization:
    """The library's filter for ``laser``: a global search where ``motion`` is None (nav2's
    alphas, 0.2: a search needs the wide motion noise, with the project's 0.1 / 0.005 / 0.01 /
    0.01 the likelihood field's global start on the Intel log's first half never found the
    robot; 10,000 particles, KLD-adaptive from 3,000, annealed), else tracking with ``motion``
    (3,000 particles, KLD-adaptive from 500)."""
    glob = motion is None
    settings = settings_for(laser, presets.GLOBAL_START if glob else None)
    return MonteCarloLocalization(
        grid,
        laser.bind(grid),
        OdometryMotionModel() if motion is None else motion,
        10_000 if glob else 3_000,
        sensor_pose=log.sensor_pose,
        max_beams=settings.max_beams,
        tempering=settings.tempering,
        rng=rng,
        kld=KLDSampling(**presets.GLOBAL_KLD) if glob else KLDSampling(),
        min_ess=0.3 if glob else None,
    )


def track(
    log: ScanLog,
    grid: OccupancyGrid,
    laser: BeamParams | LikelihoodFieldParams,
    motion: OdometryMotionModel,
    initial_pose: np.ndarray | None = None,
    final_pose: np.ndarray | None = None,
    rng: int = 0,
    progress: Any = None,
) -> Pass:
    """The poses (M, 3) of ``log``'s scans localized on ``grid`` (refined to the map), which
    are confident (:data:`CONFIDENT`) and which fit the map (its last two). Localized twice
    (:func:`_filter`), forward from ``initial_pose`` and backward from ``final_pose`` with
    ``motion`` (a global start where one is None; before a pass has settled, :func:`settled`,
    it is neither): a scan's pose is the forward pass's, or the backward pass's where only that
    one is confident, and a scan where both are confident but put it at different places (over
    :data:`CONFIDENT`'s middle two) is neither (:func:`combined`). One pass alone is confident
    at a wrong place where the building repeats itself: on FR079's first half the forward pass
    was lost, facing backwards, for a third of the way, and confident on 34 of those steps,
    2-12 m off; with the backward pass and :func:`settled`'s jumps, 9 such steps of 654
    confident (was 40 of 502)."""
    half = None if progress is None else (lambda d, t: progress(d, 2 * t))
    ahead = _pass(log, grid, laser, motion, initial_pose, rng, half)
    back = None if progress is None else (lambda d, t: progress(len(log) + d, 2 * len(log)))
    behind = _backward(log, grid, laser, motion, final_pose, ahead, rng, back)
    return combined(ahead, behind)


def combined(ahead: Pass, behind: Pass) -> Pass:
    """:func:`track`'s rule for two passes' (poses, confident, fits), both in time order."""
    off = behind[0] - ahead[0]
    _, moved, turned = CONFIDENT[:3]
    apart = (np.hypot(off[:, 0], off[:, 1]) >= moved) | (np.abs(wrap_angle(off[:, 2])) >= turned)
    use_behind = behind[1] & ~ahead[1]
    poses = np.where(use_behind[:, None], behind[0], ahead[0])
    confident = (ahead[1] | behind[1]) & ~(ahead[1] & behind[1] & apart)
    fits = np.where(use_behind, behind[2], ahead[2]) & ~(ahead[2] & behind[2] & apart)
    return poses, confident, fits


def _backward(
    log: ScanLog,
    grid: OccupancyGrid,
    laser: BeamParams | LikelihoodFieldParams,
    motion: OdometryMotionModel,
    final_pose: np.ndarray | None,
    ahead: Pass,
    rng: int,
    progress: Any,
) -> Pass:
    """The backward pass of :func:`track`, in ``log``'s order: from ``final_pose`` at the last
    scan or, where None, from the forward pass's last confident pose (a global start from the
    end of FR079's first half never settled; a forward pass is confident at its end more often
    than not, and a backward pass from a wrong pose is rarely confident); a global start where
    the forward pass was never confident."""
    last = len(log) - 1
    if final_pose is None and ahead[1].any():
        last = len(log) - 1 - int(np.argmax(ahead[1][::-1]))
        final_pose = ahead[0][last]
    part = reversed_steps(log.select(np.arange(last + 1)))
    done = _pass(part, grid, laser, motion, final_pose, rng, progress)
    poses, confident, fits = (x[::-1] for x in done)
    pad = len(log) - last - 1
    return (
        np.vstack([poses, np.full((pad, 3), np.nan)]),
        np.concatenate([confident, np.zeros(pad, dtype=bool)]),
        np.concatenate([fits, np.zeros(pad, dtype=bool)]),
    )


def reversed_steps(log: ScanLog) -> ScanLog:
    """``log`` backwards in time: each scan with the odometry from the scan after it."""
    assert log.odometry_start is not None and log.odometry_end is not None
    back = log.select(np.arange(len(log))[::-1])
    nan = np.full((1, 3), np.nan)
    return replace(
        back,
        odometry_start=np.vstack([nan, log.odometry_end[:0:-1]]),
        odometry_end=np.vstack([log.odometry_end[-1:], log.odometry_start[:0:-1]]),
    )


def _pass(
    log: ScanLog,
    grid: OccupancyGrid,
    laser: BeamParams | LikelihoodFieldParams,
    motion: OdometryMotionModel,
    initial_pose: np.ndarray | None,
    rng: int,
    progress: Any,
) -> Pass:
    """One pass of :func:`track` along ``log`` in its order."""
    mcl = _filter(log, grid, laser, None if initial_pose is None else motion, rng)
    if initial_pose is None:
        mcl.initialize_global()
    else:
        mcl.initialize(initial_pose, np.diag(presets.NAV2_INITIAL_SD) ** 2)
    matcher, moves = refiner(grid, log.range_max), log.odometry_motion()
    walls = distance_transform(grid, unknown="free")
    poses = np.full((len(log), 3), np.nan)
    confident, fits = np.zeros(len(log), dtype=bool), np.zeros(len(log), dtype=bool)
    for k in range(len(log)):
        if k > 0 and np.isfinite(moves[k]).all():
            mcl.predict(moves[k])
        mcl.update(log.scan(k))
        mean, cov = mcl.estimate()
        poses[k] = refined(matcher, log.scan(k), mean, log.sensor_pose)
        fits[k] = _on_walls(log.scan(k), poses[k], log.sensor_pose, grid, walls)
        confident[k] = _confident(mean, cov, poses[k]) and fits[k]
        if progress is not None:
            progress(k + 1, len(log))
    # Nothing before the filter has settled (a global start still searching).
    first = settled(confident, jumped(poses, moves))
    confident[:first], fits[:first] = False, False
    return poses, confident, fits


def jumped(poses: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """The scans a pass jumped into: their poses differ from the odometry's motion since the
    scan before by more than :data:`JUMP`."""
    step = relative(poses[:-1], poses[1:]) - moves[1:]
    metres, radians = JUMP
    big = (np.hypot(step[:, 0], step[:, 1]) > metres) | (np.abs(wrap_angle(step[:, 2])) > radians)
    return np.concatenate([[False], big])


def settled(confident: np.ndarray, jumps: np.ndarray | None = None, run: int = SETTLED) -> int:
    """The first scan of the first ``run`` consecutive confident ones without a jump
    (:func:`jumped`) among them (their count if none): a global start is confident now and then
    at a wrong place before it settles (on the Intel log, scans 3-6 of a global start were
    confident 6-18 m off; on FR079's first half, 5 steps facing backwards 0.6-3 m off, then a
    half turn the odometry never made)."""
    jumps = np.zeros(len(confident), dtype=bool) if jumps is None else jumps
    count = 0
    for k, c in enumerate(confident):
        count = 0 if not c else (1 if jumps[k] else count + 1)
        if count == run:
            return k - run + 1
    return len(confident)


def _confident(mean: np.ndarray, cov: np.ndarray, matched: np.ndarray) -> bool:
    """The cloud one place, and the filter's mean where the matcher puts the scan."""
    spread, moved, turned = CONFIDENT[:3]
    off = matched - mean
    return bool(
        np.sqrt(np.linalg.eigvalsh(cov[:2, :2]).max()) < spread
        and np.hypot(off[0], off[1]) < moved
        and abs(np.arctan2(np.sin(off[2]), np.cos(off[2]))) < turned
    )


def _on_walls(
    scan: Any, pose: np.ndarray, sensor_pose: np.ndarray, grid: OccupancyGrid, walls: np.ndarray
) -> bool:
    """Whether at least a share of the scan's valid end points lie within a distance of a wall
    (:data:`CONFIDENT`'s last two) at ``pose``."""
    share, near = CONFIDENT[3:]
    valid = scan.classify() == BeamClass.VALID
    if not valid.any():
        return False
    pts = end_points(scan.ranges[valid], scan.angles[valid], pose, sensor_pose)[0]
    cells = grid.world_to_cell(pts)
    inside = grid.contains(cells)
    close = np.zeros(len(pts), dtype=bool)
    close[inside] = walls[cells[inside, 1], cells[inside, 0]] < near
    return bool(close.mean() >= share)


def _learn_laser(
    tracked: ScanLog, grid: OccupancyGrid, kind: str, fit: np.ndarray, held: np.ndarray
) -> tuple[BeamParams | LikelihoodFieldParams, float]:
    """The laser model ``kind`` fitted on scans ``fit`` of ``tracked``, and its mean
    log-likelihood per beam on scans ``held``."""
    laser = fit_laser(tracked, grid, kind, fit).params
    return laser, log_likelihood_per_beam(laser, tracked, grid, held)


def log_likelihood_per_beam(
    laser: BeamParams | LikelihoodFieldParams, log: ScanLog, grid: OccupancyGrid, scans: Any
) -> float:
    """The mean log-likelihood per scored beam of ``laser`` on ``scans`` of ``log`` at its
    poses."""
    if isinstance(laser, BeamParams):
        test = beam_data(log, grid, scans)
        return float(laser.logpdf(test.z, test.z_exp).mean())
    model, total, beams = laser.bind(grid), 0.0, 0
    for k in scans:
        scan = log.scan(int(k))
        pose = log.poses[int(k)][None]  # type: ignore[index]
        total += float(model.log_likelihood(scan, pose, sensor_pose=log.sensor_pose)[0])
        beams += model.counts(scan)["scored"]
    return total / max(beams, 1)


def _learn_motion(tracked: ScanLog, fits: np.ndarray) -> OdometryMotionModel:
    """The alphas on the steps whose both ends fit the map."""
    both = np.flatnonzero(fits[1:] & fits[:-1]) + 1
    if both.size < 10:
        raise InvalidArgumentError(
            f"{tracked.source}: {both.size} tracked steps fit the map; too few to learn the "
            "motion model (is the map the recording's, the initial pose right?)"
        )
    poses, moves = tracked.poses, tracked.odometry_motion()
    assert poses is not None
    return OdometryMotionModel.fit(poses[both - 1], poses[both], moves[both])[0].params


def _numbers(laser: Any, motion: OdometryMotionModel) -> np.ndarray:
    keys = ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short")
    values = [getattr(laser, k) for k in keys if hasattr(laser, k)]
    return np.array(values + list(motion.document().values()))


def tune(
    log: ScanLog,
    grid: OccupancyGrid,
    kind: str = "beam",
    initial_pose: np.ndarray | None = None,
    rounds: int = 5,
    tolerance: float = 0.02,
    rng: int = 0,
    progress: Any = None,
) -> Tuning:
    """Learn the laser model ``kind`` (``beam`` or ``likelihood_field``) and the odometry's
    alphas from ``log`` (scans and odometry, no poses needed) on ``grid``; the first round
    localizes with the project's default laser and alphas, forward from a global start or from
    ``initial_pose`` (:func:`track`); later rounds with the models learned, between the first
    round's first and last confident poses. ``progress(round, done, total)``."""
    steps, scans = nav2_steps(log), update_scans(log)
    start = read_amcl("sensormodels-defaults", log.range_max, kind)
    laser: Any = start.laser
    motion = start.motion
    out = list[TuneRound]()
    tracked, kept = steps, np.zeros(len(steps), dtype=bool)
    final_pose = None
    for r in range(rounds):
        report = None if progress is None else (lambda d, t, r=r: progress(r, d, t))
        poses, confident, fits = track(
            steps, grid, laser, motion, initial_pose, final_pose, rng, report
        )
        if lost(confident, out):
            if out:  # this round lost the robot: keep what the rounds before learned
                break
            raise InvalidArgumentError(
                f"{log.source}: {int(confident.sum())} of {len(steps)} steps tracked "
                "confidently; too few to learn from (is the map the recording's, the initial "
                "pose right?)"
            )
        if final_pose is None:
            # Later rounds track from where this one was first and last confident: a global
            # start again would test the learned (narrower) motion noise on a search it is not
            # for.
            cut = initial_pose is None
            span = _confident_span(confident, cut)
            steps, scans = _cut(steps, span), scans[span]
            poses, confident, fits = poses[span], confident[span], fits[span]
            initial_pose, final_pose = poses[0] if cut else initial_pose, poses[-1]
        tracked, kept = replace(steps, poses=poses, pose_kind="tracked"), confident
        before = _numbers(laser, motion)
        ok = np.flatnonzero(confident)
        laser, held = _learn_laser(tracked, grid, kind, ok[0::2], ok[1::2])
        motion = _learn_motion(tracked, fits)
        out.append(TuneRound(laser, motion, held, float(confident.mean())))
        change = np.abs(_numbers(laser, motion) / np.maximum(np.abs(before), 1e-12) - 1).max()
        if r > 0 and change < tolerance:
            break
    return Tuning(out, tracked, kept, scans)


def lost(confident: np.ndarray, rounds: list[TuneRound]) -> bool:
    """Whether a round with these confident steps has lost the robot: under 20 of them, or
    under :data:`KEPT` of the best earlier round's share."""
    best = max((r.tracked_share for r in rounds), default=0.0)
    return bool(confident.sum() < 20 or confident.mean() < KEPT * best)


def _confident_span(confident: np.ndarray, cut_start: bool) -> slice:
    """The steps up to the last confident one, and from the first on where ``cut_start``."""
    first = int(np.argmax(confident)) if cut_start else 0
    return slice(first, len(confident) - int(np.argmax(confident[::-1])))


def _cut(steps: ScanLog, span: slice) -> ScanLog:
    """``steps[span]``; a first step that is not the log's first has no motion into it."""
    cut = steps.select(span)
    assert cut.odometry_start is not None
    if span.start > 0:
        cut = replace(
            cut, odometry_start=np.vstack([np.full((1, 3), np.nan), cut.odometry_start[1:]])
        )
    return cut
