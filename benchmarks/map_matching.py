"""Benchmark: map matching ([PR] eq. 6.34), 10,000 poses scored with a 100 x 100-cell local map.

Run from the repository root: ``python benchmarks/map_matching.py``. Writes
``benchmarks/results/map_matching.json`` and ``.md``. The global map is the embedded Willow
Garage map (0.05 m); the local map is cut from it (100 x 100 cells, every cell known), the poses
spread around the cut's pose. The like-for-like reference is the same correlation in NumPy
(vectorised over the cells, a loop over poses), timed on 200 of the poses.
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
from sensormodels.models.map_matching import LocalMap, MapMatchingModel

ROOT = Path(__file__).resolve().parents[1]
TARGET = "target: >= 2,000 poses/s"


def numpy_eq_6_34(model: MapMatchingModel, cells: np.ndarray, poses: np.ndarray) -> np.ndarray:
    g, res = model._global, model.grid.resolution
    x0, y0, _ = model.grid.origin
    out = np.empty(len(poses))
    for k, (x, y, t) in enumerate(poses):
        c, s = np.cos(t), np.sin(t)
        wx, wy = x + c * cells[:, 0] - s * cells[:, 1], y + s * cells[:, 0] + c * cells[:, 1]
        col, row = np.floor((wx - x0) / res).astype(int), np.floor((wy - y0) / res).astype(int)
        on = (col >= 0) & (row >= 0) & (col < g.shape[1]) & (row < g.shape[0])
        m, loc = g[row[on], col[on]], cells[on, 2]
        known = np.isfinite(m)
        m, loc = m[known], loc[known]
        mean = (m.sum() + loc.sum()) / (2 * len(m))
        out[k] = np.sum((m - mean) * (loc - mean)) / np.sqrt(
            np.sum((m - mean) ** 2) * np.sum((loc - mean) ** 2)
        )
    return out


def main() -> None:
    grid = sm.OccupancyGrid.from_yaml(ROOT / "data" / "maps" / "willow-full-0.05.yaml")
    model = MapMatchingModel(grid)
    free = np.argwhere(grid.state == 0)
    rng = np.random.default_rng(0)
    centre = grid.cell_to_world(free[len(free) // 2][::-1])
    pose = np.array([*centre, 0.3])
    local = LocalMap.cut(grid, pose, 5.0)
    local = LocalMap(np.nan_to_num(local.probability, nan=0.5), local.resolution, local.origin)
    poses = pose + rng.normal(0, 1, (10_000, 3)) * [0.5, 0.5, 0.3]
    cells = local.cells()
    assert len(cells) == 100 * 100
    load = os.getloadavg()
    ours = median_seconds(lambda: model.log_likelihood(local, poses), 7)
    start = time.process_time()
    model.log_likelihood(local, poses)
    cpu = time.process_time() - start
    ref = median_seconds(lambda: numpy_eq_6_34(model, cells, poses[:200]), 3) / 200 * 10_000
    rho, _ = model.correlation(local, poses[:200])
    np.testing.assert_allclose(rho, numpy_eq_6_34(model, cells, poses[:200]), rtol=1e-9)
    rows = [
        {"case": "sensormodels (Rust core)", "s": ours, "cpu_s": cpu, "poses_per_s": 1e4 / ours},
        {"case": "NumPy eq. 6.34, same work", "s": ref, "cpu_s": None, "poses_per_s": 1e4 / ref},
    ]
    result = {
        "load_before": load,
        "target": TARGET,
        "rows": rows,
    }
    after = os.getloadavg()
    lines = [
        "# Map matching benchmark",
        "",
        f"`python benchmarks/map_matching.py` on {machine()}; load average before "
        f"{load[0]:.2f}, after {after[0]:.2f}. 10,000 poses, a 100 x 100-cell "
        f"local map (every cell known) on the Willow map; medians. {TARGET}.",
        "",
        "| case | s for 10,000 poses | CPU s | poses/s |",
        "|---|---|---|---|",
        *(
            f"| {r['case']} | {r['s']:.3f} | "
            f"{'-' if r['cpu_s'] is None else format(r['cpu_s'], '.3f')} | "
            f"{r['poses_per_s']:,.0f} |"
            for r in rows
        ),
        "",
        f"Ratio: {ref / ours:.0f}x the NumPy reference (timed on 200 poses, scaled).",
    ]
    write_results("map_matching", result, lines)


if __name__ == "__main__":
    main()
