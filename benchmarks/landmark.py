"""Benchmark: the landmark model's scoring ([PR] Table 6.4), 10,000 poses x 20 features.

Run from the repository root: ``python benchmarks/landmark.py``. Writes
``benchmarks/results/landmark.json`` and ``.md`` with the machine. No peer library offers the
model; the like-for-like reference is the same eq. 6.40 written in NumPy (vectorised over poses
and features) in the same run.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import sensormodels as sm
from _machine import machine, median_seconds, write_results

ROOT = Path(__file__).resolve().parents[1]
TARGET = "target: >= 100 M pose-features/s"


def numpy_eq_6_40(params, landmarks, f, poses) -> np.ndarray:
    m = landmarks.xy[f[:, 3].astype(int)]
    dx, dy = m[None, :, 0] - poses[:, None, 0], m[None, :, 1] - poses[:, None, 1]
    e_r = (f[None, :, 0] - np.hypot(dx, dy)) / params.sigma_range
    e_b = (
        sm.wrap_angle(f[None, :, 1] - np.arctan2(dy, dx) + poses[:, None, 2]) / params.sigma_bearing
    )
    const = np.log(params.sigma_range * params.sigma_bearing * 2 * np.pi)
    return (-0.5 * (e_r**2 + e_b**2) - const).sum(axis=1)


def cpu_seconds(run, repeats: int) -> float:
    """Mean process CPU time of a call (both cores counted)."""
    start = time.process_time()
    for _ in range(repeats):
        run()
    return (time.process_time() - start) / repeats


def main() -> None:
    rng = np.random.default_rng(0)
    landmarks = sm.LandmarkMap.from_arrays(rng.uniform(-20, 20, (50, 2)))
    params = sm.LandmarkParams(0.1, 0.05)
    model = params.bind(landmarks)
    truth = np.array([[1.0, 2.0, 0.3]])
    f = model.sample(truth, rng)[0][:20]
    poses = truth + rng.normal(0, 1, (10_000, 3)) * [0.5, 0.5, 0.2]
    load = os.getloadavg()
    ours = median_seconds(lambda: model.log_likelihood(f, poses), 15)
    ref = median_seconds(lambda: numpy_eq_6_40(params, landmarks, f, poses), 15)
    ours_cpu = cpu_seconds(lambda: model.log_likelihood(f, poses), 15)
    ref_cpu = cpu_seconds(lambda: numpy_eq_6_40(params, landmarks, f, poses), 15)
    np.testing.assert_allclose(
        model.log_likelihood(f, poses), numpy_eq_6_40(params, landmarks, f, poses), rtol=1e-9
    )
    rows = [
        {
            "case": "sensormodels (Rust core)",
            "ms": ours * 1e3,
            "cpu_ms": ours_cpu * 1e3,
            "M_pose_features_per_s": 2e5 / ours / 1e6,
        },
        {
            "case": "NumPy eq. 6.40, same work",
            "ms": ref * 1e3,
            "cpu_ms": ref_cpu * 1e3,
            "M_pose_features_per_s": 2e5 / ref / 1e6,
        },
    ]
    result = {
        "load_before": load,
        "target": TARGET,
        "rows": rows,
    }
    after = os.getloadavg()
    lines = [
        "# Landmark model benchmark",
        "",
        f"`python benchmarks/landmark.py` on {machine()}; load average before "
        f"{load[0]:.2f}, after {after[0]:.2f}. 10,000 poses x 20 range-bearing "
        f"features, medians of 15 runs. {TARGET}.",
        "",
        "| case | ms (wall, median) | CPU ms (mean) | M pose-features/s |",
        "|---|---|---|---|",
        *(
            f"| {r['case']} | {r['ms']:.2f} | {r['cpu_ms']:.2f} | "
            f"{r['M_pose_features_per_s']:.0f} |"
            for r in rows
        ),
        "",
        f"Ratio: {ref / ours:.1f}x the NumPy reference. Two cores; the core's atan2 is its own "
        "(branch-free, vectorising; within 2e-15 of the C library's).",
    ]
    write_results("landmark", result, lines)


if __name__ == "__main__":
    main()
