#!/usr/bin/env python3
"""Does the impact levels' stiffer modulus change the calibrated beads' bulk behaviour?

    .venv/bin/python bench/calibration_modulus.py [--moduli 5e7,2e8] [--seeds 11,12,13] [--runs DIR] [--jobs 2]

The glass beads were calibrated (campaign/model/calibrated/glass-beads-bulk.json) with their bulk tests at the
catalogue's DEM modulus, 5e7 Pa; draft and above simulate impacts at 2e8 Pa (``contacts.simulated_material``).  A
calibrated entry needs a variant per level only where the level changes what it was fitted to.  Here the
calibrated point, its parameters unchanged (this fits nothing), runs every target test of its spec at each
modulus on the same fresh seeds; each target's mean, standard deviation and the change against the scatter say
whether one entry serves every level.

Writes bench/results/calibration_modulus.md (and .csv).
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

RECORD = benchlib.ROOT / "campaign" / "core" / "calibrated" / "glass-beads-bulk.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--moduli", default="2e8", help="the grains' DEM Young's modulus, Pa, beside the record's own "
                    "validation (its seeds, at the modulus it was calibrated at)")
    benchlib.replicate_args(ap, seeds="11,12,13")
    args = ap.parse_args()

    root = benchlib.runs_root(args.runs)
    record = json.loads(RECORD.read_text())
    cal = record["calibration"]
    base = load_calibration_spec(benchlib.ROOT / cal["spec"])
    seeds = tuple(int(s) for s in args.seeds.split(","))
    rows = [{"youngs_modulus": record["material"]["youngs_modulus"], "target": t.name, "test": t.test, "field": t.field,
             "n": cal["validation"]["targets"][t.name]["n"], "mean": cal["validation"]["targets"][t.name]["mean"],
             "sd": cal["validation"]["targets"][t.name]["sd"],
             "values": " ".join(f"{x:.4g}" for x in cal["validation"]["targets"][t.name]["values"]),
             "value": t.value, "tolerance": t.tolerance, "wall_s": None, "source": f"the record's validation, seeds "
             f"{cal['validation_seeds']}, commit {cal['commit'][:12]}"} for t in base.targets]
    for E in (float(x) for x in args.moduli.split(",")):
        spec = dataclasses.replace(base, material=dataclasses.replace(base.material, youngs_modulus=E))
        t0 = time.time()
        got = evaluate(spec, [cal["best"]["x"]], seeds, root, args.jobs, log=lambda m: print(f"[{E:g} Pa] {m}", flush=True))[0]
        for t in spec.targets:
            v = got["targets"][t.name]["values"]
            rows.append({"youngs_modulus": E, "target": t.name, "test": t.test, "field": t.field, "n": len(v),
                         "mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                         "values": " ".join(f"{x:.4g}" for x in v), "value": t.value, "tolerance": t.tolerance,
                         "wall_s": time.time() - t0, "source": "measured here"})
    benchlib.write_csv(benchlib.RESULTS / "calibration_modulus.csv", rows)
    moduli = sorted({r["youngs_modulus"] for r in rows})
    lines = [f"The calibrated point of `{RECORD.relative_to(benchlib.ROOT)}` (its parameters unchanged) on seeds "
             f"{args.seeds}, every target test at each modulus; the first column is the record's own validation "
             f"({rows[0]['source']}). 'change': the last modulus against the first, in "
             "standard errors of the difference (se = sd / sqrt(n)).\n",
             "| target | " + " | ".join(f"{E:g} Pa (mean, sd)" for E in moduli) + " | change | in standard errors | target |",
             "|---|" + "---|" * len(moduli) + "---|---|---|"]
    for name in dict.fromkeys(r["target"] for r in rows):
        rs = {r["youngs_modulus"]: r for r in rows if r["target"] == name}
        a, b = rs[moduli[0]], rs[moduli[-1]]
        se = np.hypot(*(((r["sd"] or 0.0) / np.sqrt(r["n"])) for r in (a, b)))
        z = f"{abs(b['mean'] - a['mean']) / se:.1f}" if se > 0 else "- (one sample)"
        cells = " | ".join(f"{rs[E]['mean']:.4g}, {rs[E]['sd']:.2g}" if rs[E]["sd"] is not None else f"{rs[E]['mean']:.4g}"
                           for E in moduli)
        lines.append(f"| {name} ({a['test']} {a['field']}) | {cells} | {b['mean'] - a['mean']:+.3g} | {z} | "
                     f"{a['value']:g} +/- {a['tolerance']:g} |")
    benchlib.write_md(benchlib.RESULTS / "calibration_modulus.md",
                      "The calibrated beads' bulk tests at the impact levels' modulus", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
