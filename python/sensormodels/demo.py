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

import html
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
) -> tuple[list[tuple[str, str]], BeamParams]:
    """Learn the beam model on ``fit_scans`` and score it and the AMCL defaults on
    ``score_scans``; write the fit's picture. Returns the rows and the learned model."""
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
    return rows, m


def field_step(
    log: ScanLog, grid: OccupancyGrid, score_scans: np.ndarray, out: Path
) -> list[tuple[str, str]]:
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
    return [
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


def localization_step(
    log: ScanLog,
    grid: OccupancyGrid,
    beam: BeamParams,
    fit_scans: np.ndarray,
    out: Path,
    bar: Any,
) -> list[tuple[str, str]]:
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
        grid, out / "localization.png", require_poses(log), estimates
    )
    first = info["first_within_at_scan"]
    rmse = (
        f"RMSE {info['rmse_m'] * 100:.1f} cm, {np.degrees(info['rmse_rad']):.2f} deg from there on"
        if info["converged"]
        else "never settled"
    )
    return [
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


def write_report(out: Path, rows: list[tuple[str, str]], pictures: list[str]) -> Path:
    """``out/report.html``: the table and the pictures."""
    cells = "\n".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows
    )
    images = "\n".join(
        f'<figure><img src="{name}" alt="{name}"><figcaption>{name}</figcaption></figure>'
        for name in pictures
        if (out / name).is_file()
    )
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>sensormodels demo</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
th{{text-align:left;vertical-align:top;padding-right:1em}}td{{padding-bottom:.4em}}
img{{max-width:100%}}figure{{margin:1em 0}}</style></head>
<body><h1>sensormodels demo: the Intel Research Lab log</h1>
<table>{cells}</table>
{images}
</body></html>
"""
    path = out / "report.html"
    path.write_text(page)
    return path


def map_step(
    log: ScanLog, map_scans: np.ndarray, resolution: float, out: Path, console: Console
) -> tuple[list[tuple[str, str]], OccupancyGrid]:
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
    return rows, grid


def run_demo(out: Path, data: Path | None = None, resolution: float = 0.05) -> int:
    """Run the demo, writing into ``out``; returns the exit status."""
    console = Console()
    data_dir = find_data(data)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    log = read_log(data_dir / INTEL_LOG)
    rows = [
        ("log", f"{log.source}: {len(log)} scans x {log.beams} beams, poses {log.pose_kind}"),
        ("skipped records", ", ".join(f"{k}: {v}" for k, v in log.skipped.items()) or "none"),
    ]
    map_scans, fit_scans, score_scans = held_out_split(len(log))
    map_rows, grid = map_step(log, map_scans, resolution, out, console)
    rows += map_rows
    beam_rows, beam = beam_model_step(log, grid, fit_scans, score_scans, out)
    rows += beam_rows
    rows += field_step(log, grid, score_scans, out)
    with Progress(console=console, transient=True) as bar:
        rows += localization_step(log, grid, beam, fit_scans, out, bar)
    rows.append(("total time", f"{time.perf_counter() - start:.2f} s"))
    pictures = ["intel_map.png", "beam_fit.png", "likelihood_field.png", "localization.png"]
    rows.append(("report", str(write_report(out, rows, pictures))))

    table = Table(title="sensormodels demo", show_header=False)
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
    return 0
