#!/usr/bin/env python3
"""Run the hard cases (campaigns/hard/*.toml, draft level) and tabulate their stability.

    .venv/bin/python bench/hard_cases.py [--runs DIR] [--jobs 2]

Writes bench/results/hard_cases.md: state, wall time, d, t_c, a_peak, a_stop and the flags of each.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

import benchlib

import campaign

ROOT = benchlib.ROOT
CLI = [sys.executable, "-m", "campaign.cli"]


def fmt(x, scale: float = 1.0) -> str:
    return f"{x * scale:.3g}" if isinstance(x, float) and math.isfinite(x) else "-"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    root = benchlib.runs_root(args.runs)
    lines = ["| case | state | wall (min) | grains | d (cm) | t_c (ms) | a_peak (m/s^2) | a_stop (m/s^2) | flags |",
             "|---|---|---|---|---|---|---|---|---|"]
    for spec in sorted((ROOT / "campaigns" / "hard").glob("*.toml")):
        t0 = time.time()
        subprocess.run(CLI + ["run", str(spec), "-j", str(args.jobs), "--runs", str(root)], cwd=ROOT,
                       capture_output=True, text=True)
        wall = (time.time() - t0) / 60
        rep = json.loads(subprocess.run(CLI + ["status", str(spec), "--json", "--runs", str(root)], cwd=ROOT,
                                        capture_output=True, text=True).stdout)
        imp = [r for r in rep["runs"] if r["kind"] == "impact"][0]
        df = campaign.results(spec, runs=root)
        if len(df):
            r = df.iloc[0]
            row = (f"| {spec.stem} | {imp['state']} | {wall:.1f} | {int(r.n_grains)} | {fmt(r.d, 100)} | {fmt(r.t_c, 1000)} | "
                   f"{fmt(r.a_peak)} | {fmt(r.a_stop)} | {r['flags'] or '-'} |")
        else:
            row = f"| {spec.stem} | {imp['state']} ({imp.get('reason')}) | {wall:.1f} | - | - | - | - | - | - |"
        print(row, flush=True)
        lines.append(row)
    out = ROOT / "bench" / "results" / "hard_cases.md"
    benchlib.write_md(out, "Hard cases", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
