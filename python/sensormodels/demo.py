"""``sensormodels demo``: the whole chain on the real data embedded in the repository.

Reads the Intel Research Lab corrected log and follows the held-out protocol
(:func:`sensormodels.learning.held_out_split`): builds the occupancy grid from the even scans'
corrected poses ([PR] Table 9.1) and writes it (map_server yaml + pgm, and a picture with a few
scans), learns the beam model by EM on scans 1 mod 4 ([PR] Table 6.2; picture of the fit), scores
it and the AMCL defaults on scans 3 mod 4, shows the likelihood field and scan-matches on it,
localizes globally with the learned beam model (Monte Carlo localization from the raw odometry,
scored against the corrected poses it never sees), and writes ``report.html`` with the pictures
and the table it prints.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from .evaluation.held_out import held_out_split, mean_log_likelihood
from .geometry import end_points
from .grid import OccupancyGrid
from .io.amcl import read_amcl
from .io.log import read_log
from .learning import beam_data, require_poses
from .mapping import build_map
from .models.beam import BeamParams
from .models.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .plot import save_field_picture, save_fit_pictures, save_map_picture
from .report import Section, write_report
from .scan import ScanLog

INTEL_LOG = Path("carmen") / "intel-corrected.log.gz"


def find_data(data: Path | None) -> Path:
    """The data directory: ``data`` if given, else ``./data``, else the source checkout's."""
    candidates = (
        [data]
        if data is not None
        else [
            Path.cwd() / "data",
            Path(__file__).resolve().parents[2] / "data",
        ]
    )
    for candidate in candidates:
        if candidate is not None and (candidate / INTEL_LOG).is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(
        f"--data: no {INTEL_LOG} under {tried}; run from the repository root or pass --data"
    )


def beam_model_step(
    log: ScanLog, grid: OccupancyGrid, fit_scans: np.ndarray, score_scans: np.ndarray, out: Path
) -> tuple[list[tuple[str, str]], BeamParams, Section]:
    """Learn the beam model on ``fit_scans`` and score it and the AMCL defaults on
    ``score_scans``; write the fit's picture. Returns the rows, the learned model and the
    report's section."""
    t0 = time.perf_counter()
    fit_data = beam_data(log, grid, fit_scans)
    fit = BeamParams.fit(fit_data.z, fit_data.z_exp, log.range_max)
    m = fit.params
    score_data = beam_data(log, grid, score_scans)
    learned = mean_log_likelihood(m, score_data)
    nav2, ros1 = (
        mean_log_likelihood(read_amcl(name, log.range_max, "beam").laser, score_data)  # type: ignore[arg-type]
        for name in ("nav2-defaults", "ros1-defaults")
    )
    picture = save_fit_pictures(m, fit_data.z, fit_data.z_exp, fit, out / "beam_fit.png")
    rows = [
        (
            "beam model (EM)",
            f"z_hit {m.z_hit:.3f}, z_short {m.z_short:.3f}, z_max {m.z_max:.3f}, "
            f"z_rand {m.z_rand:.3f}, sigma_hit {m.sigma_hit:.4f} m, lambda_short "
            f"{m.lambda_short:.3g} from {len(fit_data)} beams of scans 1 mod 4, "
            f"{fit.iterations} iterations, {time.perf_counter() - t0:.2f} s",
        ),
        (
            "held-out score",
            f"log-likelihood per beam on scans 3 mod 4: learned {learned:.3f}, "
            f"nav2 defaults {nav2:.3f}, ROS 1 defaults {ros1:.3f}",
        ),
        ("fit picture", f"{picture} (histograms at z* = 3 m and 4 m, EM trace)"),
    ]
    section = _beam_section(m, fit, len(fit_data), (learned, nav2, ros1), picture)
    return rows, m, section


def _beam_section(
    m: BeamParams, fit: Any, beams: int, scores: tuple[float, float, float], picture: Path
) -> Section:
    return Section(
        "Beam model, learned by EM",
        "The mixture of [PR] Table 6.1 fitted to this robot's own readings explains readings it "
        "never saw better than the AMCL defaults do (higher is better).",
        [
            ("fitted on", f"{beams} beams of scans 1 mod 4, {fit.iterations} iterations"),
            (
                "z_hit, z_short, z_max, z_rand",
                f"{m.z_hit:.3f}, {m.z_short:.3f}, {m.z_max:.3f}, {m.z_rand:.3f}",
            ),
            ("sigma_hit, lambda_short", f"{m.sigma_hit:.4f} m, {m.lambda_short:.3g} 1/m"),
        ],
        (
            ["model", "log-likelihood per beam, held-out scans 3 mod 4 (nats)"],
            [
                ["learned (EM)", f"{scores[0]:.3f}"],
                ["nav2 defaults", f"{scores[1]:.3f}"],
                ["ROS 1 defaults", f"{scores[2]:.3f}"],
            ],
        ),
        picture,
        "The learned mixture against the histogram of readings at two expected ranges z*, and "
        "the EM's log-likelihood per beam at each iteration.",
    )


def field_step(
    log: ScanLog, grid: OccupancyGrid, score_scans: np.ndarray, out: Path
) -> tuple[list[tuple[str, str]], Section]:
    """The likelihood field of the map and scan matching on it: scan-to-map of held-out scans
    from a 0.3 m / 10 deg perturbation, scan-to-scan of consecutive pairs; the field picture."""
    from .evaluation.matching import evaluate_scan_to_map, evaluate_scan_to_scan
    from .matching import ScanMatcher

    t0 = time.perf_counter()
    model = LikelihoodFieldModel(grid, LikelihoodFieldParams(0.9, 0.1, 0.05, log.range_max, 1.0))
    build_ms = (time.perf_counter() - t0) * 1e3
    held = log.select(score_scans)
    s2m = evaluate_scan_to_map(held, grid, scans=60)
    s2s = evaluate_scan_to_scan(log, pairs=60)
    matcher = ScanMatcher(model)
    poses = require_poses(log)
    rng = np.random.default_rng(0)
    matches = []
    for k in score_scans[:: max(len(score_scans) // 5, 1)][:5]:
        start = poses[k] + [*(0.3 * rng.standard_normal(2)), np.radians(10)]
        pose = matcher.match(log.scan(k), start, log.sensor_pose).pose
        before, after = (
            end_points(log.ranges[k], log.angles, p, log.sensor_pose)[0] for p in (start, pose)
        )
        matches.append((before, after, pose))
    # The picture with a wider sigma than the matcher's, so that the field reads at a glance.
    shown = LikelihoodFieldModel(grid, LikelihoodFieldParams(0.9, 0.1, 0.15, log.range_max, 1.0))
    picture = save_field_picture(shown, out / "likelihood_field.png", matches)
    cm, deg = 100.0, 180.0 / np.pi
    section = _field_section(s2m, s2s, picture)
    rows = [
        ("likelihood field", f"[PR] Table 6.3 on the map, built in {build_ms:.0f} ms"),
        (
            "scan-to-map",
            f"{s2m['scans']} held-out scans from 0.3 m / 10 deg off: median "
            f"{s2m['translation_error_m']['median'] * cm:.1f} cm, "
            f"{s2m['rotation_error_rad']['median'] * deg:.2f} deg, "
            f"{s2m['converged_within_2cm']:.0%} within 2 cm ("
            f"{s2m['agrees_with_from_reference_2cm']:.0%} within 2 cm of the match from the "
            f"reference pose, itself {s2m['from_reference_m']['median'] * cm:.1f} cm off), "
            f"{s2m['ms_per_scan']:.1f} ms a scan",
        ),
        (
            "scan-to-scan",
            f"{s2s['pairs']} consecutive pairs: median "
            f"{s2s['translation_error_m']['median'] * cm:.1f} cm, "
            f"{s2s['rotation_error_rad']['median'] * deg:.2f} deg "
            f"(point-to-line ICP {s2s['icp_translation_error_m']['median'] * cm:.1f} cm, "
            f"{s2s['icp_rotation_error_rad']['median'] * deg:.2f} deg)",
        ),
        ("field picture", f"{picture} (field at sigma 0.15 m; 5 matched scans over the map)"),
    ]
    return rows, section


def _field_section(s2m: dict[str, Any], s2s: dict[str, Any], picture: Path) -> Section:
    cm, deg = 100.0, 180.0 / np.pi
    return Section(
        "Likelihood field and scan matching",
        "[PR] Table 6.3's field on the map scores a scan by the distance of its end points to "
        "the walls; maximising it aligns a scan with the map to about 2 cm.",
        table=(
            ["matching", "pairs / scans", "median error (cm)", "median error (deg)"],
            [
                [
                    "scan-to-map, from 0.3 m / 10 deg off",
                    str(s2m["scans"]),
                    f"{s2m['translation_error_m']['median'] * cm:.1f}",
                    f"{s2m['rotation_error_rad']['median'] * deg:.2f}",
                ],
                [
                    "scan-to-scan, consecutive",
                    str(s2s["pairs"]),
                    f"{s2s['translation_error_m']['median'] * cm:.1f}",
                    f"{s2s['rotation_error_rad']['median'] * deg:.2f}",
                ],
                [
                    "point-to-line ICP, consecutive",
                    str(s2s["pairs"]),
                    f"{s2s['icp_translation_error_m']['median'] * cm:.1f}",
                    f"{s2s['icp_rotation_error_rad']['median'] * deg:.2f}",
                ],
            ],
        ),
        picture=picture,
        caption="The field (bright near walls, sigma 0.15 m for the picture) with five held-out "
        "scans before (perturbed) and after matching.",
    )


def localization_step(
    log: ScanLog,
    grid: OccupancyGrid,
    beam: BeamParams,
    fit_scans: np.ndarray,
    out: Path,
    bar: Any,
) -> tuple[list[tuple[str, str]], Section]:
    """Global Monte Carlo localization along the whole log with the learned beam model and the
    global-start settings, 10,000 particles adapting by KLD sampling (3,000 at least), updates
    annealed to keep 30 % of the particles effective, relocalizing where the fit stays below the
    1st percentile of the fit at the reference poses of ``fit_scans`` (the scans the model was
    learned on)."""
    from .evaluation.localization import fit_threshold, run_localization
    from .io.amcl import settings_for
    from .localization import KLDSampling, Relocalization
    from .plot import save_localization_picture
    from .presets import GLOBAL_KLD, GLOBAL_START

    settings = settings_for(beam, GLOBAL_START)
    threshold = fit_threshold(log.select(fit_scans), grid, settings, 0.01)
    task = bar.add_task("localizing globally", total=len(log))
    info, estimates = run_localization(
        log,
        grid,
        settings,
        10_000,
        global_start=True,
        rng=0,
        progress=lambda d, _t: bar.update(task, completed=d),
        kld=KLDSampling(**GLOBAL_KLD),
        min_ess=0.3,
        relocalize=Relocalization(threshold),
    )
    picture = save_localization_picture(
        grid, out / "localization.png", require_poses(log), estimates, info["relocalized_at_scan"]
    )
    first = info["first_within_at_scan"]
    rmse = (
        f"RMSE {info['rmse_m'] * 100:.1f} cm, {np.degrees(info['rmse_rad']):.2f} deg from there on"
        if info["converged"]
        else "never settled"
    )
    section = _localization_section(info, picture, len(log), first)
    rows = [
        (
            "global localization",
            f"10,000 particles spread over the free cells (KLD-adaptive, at least 3,000, median "
            f"{info['particles_median']:.0f}), learned beam model on "
            f"{settings.max_beams} beams: first within "
            f"0.2 m / 0.1 rad at scan {first}, {info['within_after_first']:.1%} of scans within "
            f"from there on (RMSE {info['rmse_after_first_m'] * 100:.1f} cm); within for good "
            f"from scan {info['converged_at_scan']}, {rmse}; relocalized "
            f"{info['relocalized']} {'time' if info['relocalized'] == 1 else 'times'} "
            f"(threshold {threshold:.2f} nats a beam); "
            f"{info['ms_per_update']:.1f} ms an update",
        ),
        ("localization picture", f"{picture} (estimates, refined by scan matching, and reference)"),
    ]
    return rows, section


def _localization_section(info: dict[str, Any], picture: Path, scans: int, first: Any) -> Section:
    return Section(
        "Global localization",
        "The particle filter with the learned beam model finds the robot from nowhere on the raw "
        "odometry and keeps it to a few centimetres of the corrected poses it never sees.",
        [
            ("start", "10,000 particles over the free cells, KLD-adaptive (at least 3,000)"),
            ("first within 0.2 m and 0.1 rad", f"scan {first} of {scans}"),
            ("share of scans within after that", f"{info['within_after_first']:.1%}"),
            ("RMSE after first within", f"{info['rmse_after_first_m'] * 100:.1f} cm"),
            ("relocalizations", str(info["relocalized"])),
            ("time an update", f"{info['ms_per_update']:.1f} ms"),
        ],
        picture=picture,
        caption="Estimates (refined by scan matching) against the corrected reference poses.",
    )


def map_step(
    log: ScanLog, map_scans: np.ndarray, resolution: float, out: Path, console: Console
) -> tuple[list[tuple[str, str]], OccupancyGrid, Section]:
    """Map the Intel lab from ``map_scans`` ([PR] Table 9.1); write the map and its picture."""
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task("mapping the Intel lab", total=len(map_scans))
        t0 = time.perf_counter()
        result = build_map(
            log.select(map_scans),
            resolution,
            progress=lambda d, _t: bar.update(task, completed=d),
        )
        map_seconds = time.perf_counter() - t0
    grid = result.grid
    counts = grid.counts()
    yaml_path = grid.to_yaml(out / "intel_map.yaml")
    picture = save_map_picture(grid, out / "intel_map.png", log=log, scans=[0, 300, 600, 900])
    rows = [
        (
            "map",
            f"{grid.width} x {grid.height} cells at {resolution} m from the {len(map_scans)} "
            f"even scans in {map_seconds:.2f} s",
        ),
        (
            "cells",
            f"free {counts['free']}, occupied {counts['occupied']}, unknown {counts['unknown']}",
        ),
        ("beams", f"{result.hits} hits, {result.cleared} clearing only, {result.skipped} skipped"),
        ("map files", f"{yaml_path}, {yaml_path.with_suffix('.pgm')}"),
        ("picture", f"{picture} (trajectory and scans 0, 300, 600, 900)"),
    ]
    section = Section(
        "Map",
        "The occupancy grid of [PR] Table 9.1 from the even scans at their corrected poses: the "
        "map every model below is scored on.",
        [
            ("size", f"{grid.width} x {grid.height} cells of {resolution} m"),
            (
                "cells",
                f"free {counts['free']}, occupied {counts['occupied']}, "
                f"unknown {counts['unknown']}",
            ),
            ("beams", f"{result.hits} hits, {result.cleared} no-return (clearing only)"),
        ],
        picture=picture,
        caption="The map with the corrected trajectory and scans 0, 300, 600 and 900.",
    )
    return rows, grid, section


def _console() -> Console:
    """Rich output on a terminal; plain, unwrapped lines into a file or a pipe."""
    if sys.stdout.isatty():
        return Console()
    return Console(width=200, soft_wrap=True, no_color=True)


def _log_section(log: ScanLog) -> tuple[list[tuple[str, str]], Section]:
    skipped = ", ".join(f"{v} {k} lines" for k, v in log.skipped.items()) or "none"
    rows = [
        ("log", f"{log.source}: {len(log)} scans x {log.beams} beams, poses {log.pose_kind}"),
        ("records not used", f"{skipped} (not laser scans)"),
    ]
    section = Section(
        "The log",
        "The Intel Research Lab's corrected CARMEN log: the scans, the raw odometry, and the "
        "SLAM-corrected poses that serve as the reference.",
        [
            ("log", f"{Path(log.source).name}: {len(log)} scans x {log.beams} beams"),
            ("records not used", f"{skipped} (not laser scans)"),
            ("held-out split", "even scans: map; scans 1 mod 4: fit; scans 3 mod 4: score"),
        ],
    )
    return rows, section


def run_demo(out: Path, data: Path | None = None, resolution: float = 0.05) -> int:
    """Run the demo, writing into ``out``; returns the exit status."""
    console = _console()
    data_dir = find_data(data)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    log = read_log(data_dir / INTEL_LOG)
    rows, first = _log_section(log)
    sections = [first]
    map_scans, fit_scans, score_scans = held_out_split(len(log))
    map_rows, grid, section = map_step(log, map_scans, resolution, out, console)
    rows, sections = rows + map_rows, [*sections, section]
    beam_rows, beam, section = beam_model_step(log, grid, fit_scans, score_scans, out)
    rows, sections = rows + beam_rows, [*sections, section]
    field_rows, section = field_step(log, grid, score_scans, out)
    rows, sections = rows + field_rows, [*sections, section]
    with Progress(console=console, transient=True) as bar:
        loc_rows, section = localization_step(log, grid, beam, fit_scans, out, bar)
    rows, sections = rows + loc_rows, [*sections, section]
    total = time.perf_counter() - start
    rows.append(("total time", f"{total:.2f} s"))
    intro = (
        f"The whole chain on the real data in the repository, in {total:.0f} s: a map, the beam "
        "model learned from the robot's own readings and scored on readings it never saw, scan "
        "matching on the likelihood field, and global localization."
    )
    commands = ["pip install .", f"sensormodels demo --out {out.name}"]
    page = write_report(out / "report.html", "sensormodels demo", intro, sections, commands)
    rows.append(("report", str(page)))
    if not sys.stdout.isatty():  # a file or a pipe: one plain line a fact
        print("\n".join(f"{key}: {value}" for key, value in rows))
        return 0
    table = Table(title="sensormodels demo", show_header=False)
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
    return 0
