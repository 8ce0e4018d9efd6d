#!/usr/bin/env python3
"""Is the calibration's packing test converged in its width?  The best point, re-measured in wider cylinders.

    .venv/bin/python bench/calibration_width.py [--widths 5,10] [--seeds 11,12,13] [--runs DIR] [--jobs 2]

The calibration (campaigns/calibration/glass-beads-bulk.toml) measures the rocked bulk density in a
cylinder of radius ``cylinder_d`` mean grain diameters, averaged over the core 2 d_max inside the wall.
At 5 d that core is ~3 d wide (~900 grains in all): a small sample whose seed scatter (57 kg/m^3 on
three fresh seeds) is twice the target's tolerance.  Here the calibrated point of
bench/results/calibration-glass-beads-bulk.json (its parameters unchanged: this measures the test,
it fits nothing) is re-measured at each width on the same seeds; the density's mean, standard
deviation and cost per run show where the test converges and what the calibration should use.

Writes bench/results/calibration_width.md (and .csv).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

import benchlib

from campaign.run.calibrate import evaluate, load_calibration_spec

RECORD = benchlib.RESULTS / "calibration-glass-beads-bulk.json"
SPEC = benchlib.ROOT / "campaigns" / "calibration" / "glass-beads-bulk.toml"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--widths", default="5,10", help="cylinder radii in mean grain diameters")
    benchlib.replicate_args(ap, seeds="11,12,13")
    args = ap.parse_args()

    root = benchlib.runs_root(args.runs)
    record = json.loads(RECORD.read_text())
    best = record["calibration"]["best"]
    base = load_calibration_spec(SPEC)
    density = [t for t in base.targets if t.test == "packing"]
    seeds = tuple(int(s) for s in args.seeds.split(","))
    rows = []
    for w in (float(x) for x in args.widths.split(",")):
        tests = {**base.tests, "packing": {**base.tests.get("packing", {}), "cylinder_d": w}}
        spec = dataclasses.replace(base, targets=tuple(density), tests=tests)
        t0 = time.time()
        got = evaluate(spec, [best["x"]], seeds, root, args.jobs, log=lambda m: print(f"[{w:g} d] {m}", flush=True))[0]
        v = got["targets"][density[0].name]["values"]
        rows.append({"cylinder_d": w, "seeds": " ".join(map(str, seeds)), "n": len(v),
                     "density_mean": float(np.mean(v)), "density_sd": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                     "density_se": float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None,
                     "values": " ".join(f"{x:.1f}" for x in v), "target": density[0].value,
                     "tolerance": density[0].tolerance, "wall_s": time.time() - t0})
    benchlib.write_csv(benchlib.RESULTS / "calibration_width.csv", rows)
    p = best["params"]
    lines = [f"The calibrated point (friction {p['friction']:.3f}, rolling friction {p['rolling_friction']:.3f}, "
             f"restitution {p['restitution']:.3f}; {RECORD.name}) re-measured, unchanged, on seeds {args.seeds}. "
             f"Target {density[0].value:g} +/- {density[0].tolerance:g} kg/m^3 ({density[0].source}).\n",
             "| cylinder radius (d_mean) | rocked bulk density (kg/m^3) | sd over seeds | standard error | per seed | "
             "wall time (s, this point) |", "|---|---|---|---|---|---|"]
    for r in rows:
        sd = f"{r['density_sd']:.0f}" if r["density_sd"] is not None else "-"
        se = f"{r['density_se']:.0f}" if r["density_se"] is not None else "-"
        lines.append(f"| {r['cylinder_d']:g} | {r['density_mean']:.0f} | {sd} | {se} | {r['values']} | {r['wall_s']:.0f} |")
    benchlib.write_md(benchlib.RESULTS / "calibration_width.md", "The calibration's packing test against its width",
                      "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
