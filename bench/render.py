#!/usr/bin/env python3
"""Time `campaign show` on a bed of >= 20,000 drawn grains, headless (Mesa EGL).

    .venv/bin/python bench/render.py [RUN_DIR ...]

Without arguments: a synthetic snapshot of 40,000 grains (20,000 drawn in the half bed) written
as a run folder, plus every done impact of campaigns/demo.toml that has snapshots.  Prints the
median of 3 renders of each and writes bench/results/render.csv.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import benchlib

from campaign.model.geometry import impactor_stl, read_stl
from campaign.present.viz import show_run

ROOT = benchlib.ROOT


def synthetic_run(folder: Path, n: int = 40000) -> Path:
    """A run folder with one snapshot of n grains in a cylinder and a sphere mesh, like a real run."""
    import pyvista as pv

    rng = np.random.default_rng(1)
    R_b, d = 0.06, 0.004
    pts = []
    while len(pts) < n:
        p = rng.uniform([-R_b, -R_b, 0], [R_b, R_b, 0.25], size=(n, 3))
        pts += list(p[np.hypot(p[:, 0], p[:, 1]) < R_b - d])
    pts = np.array(pts[:n])
    run = folder / "bench-render" / "impact-synthetic"
    (run / "snapshots").mkdir(parents=True, exist_ok=True)
    cloud = pv.PolyData(pts)
    cloud["id"] = np.arange(1, n + 1, dtype=np.int32)
    cloud["type"] = np.ones(n, dtype=np.int32)
    cloud["v"] = rng.normal(0, 0.1, (n, 3))
    cloud["f"] = np.zeros((n, 3))
    cloud["radius"] = rng.uniform(0.0018, 0.0024, n)
    cloud.save(str(run / "snapshots" / "grains_0.vtp"))
    tri = read_stl(impactor_stl("sphere", 0.0191, 0.0, 3))
    faces = np.hstack([[3, 3 * i, 3 * i + 1, 3 * i + 2] for i in range(len(tri))])
    mesh = pv.PolyData(tri.reshape(-1, 3) + [0, 0, 0.2], faces)
    mesh.save(str(run / "snapshots" / "impactor_0.vtk"), binary=False)
    (run / "params.json").write_text(json.dumps({"kind": "impact", "params": {
        "timestep": 1e-5, "relax_steps": 0, "bed_radius": R_b, "impactor": "synthetic", "v_c": 0.0, "g_eff": 9.81,
        "bed_dir": "none"}}))
    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dirs", nargs="*", help="impact run folders with snapshots (default: a synthetic one and "
                    "the demo's)")
    runs = [Path(a) for a in ap.parse_args().run_dirs]
    tmp = Path(tempfile.mkdtemp())
    if not runs:
        runs = [synthetic_run(tmp)]
        demo = ROOT / "runs" / "demo"
        runs += sorted(d for d in demo.glob("impact-*") if (d / "snapshots").is_dir())[:2]
    rows = []
    for run in runs:
        times, info = [], None
        for k in range(3):
            t0 = time.time()
            info = show_run(run, out=tmp / f"show-{run.name}-{k}.png")
            times.append(time.time() - t0)
        med = statistics.median(times)
        rows.append({"run": run.name, "grains_in_bed": info["n_grains"], "grains_drawn": info["n_drawn"],
                     "median_s": f"{med:.2f}", "times_s": " ".join(f"{t:.2f}" for t in times)})
        print(f"{run.name}: {info['n_drawn']} of {info['n_grains']} grains drawn, median {med:.1f} s ({rows[-1]['times_s']})")
    out = ROOT / "bench" / "results" / "render.csv"
    benchlib.write_csv(out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
