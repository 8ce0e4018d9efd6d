#!/usr/bin/env python3
"""The container-size effect (the paper's Fig. 5): slope of d(v_c) above 2 m/s, 28 cm against 14.6 cm.

    .venv/bin/python bench/container_effect.py [--runs DIR]

Needs campaigns/paper/fig5-container-28cm.toml and -14.6cm.toml run (bench/paper_campaigns.py runs
them); prints both fits and their ratio beside the paper's ~1.3 and writes bench/results/container.md.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import benchlib

import campaign
from campaign.science.analysis import _linear_lsq

ROOT = benchlib.ROOT


def slope_above(df, v_min=2.0):
    sub = df[df.v_c >= v_min - 1e-9]
    f = _linear_lsq(np.column_stack([sub.v_c, np.ones(len(sub))]), sub.d.to_numpy(), ["slope", "d0"])
    return f


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    root = benchlib.runs_root(ap.parse_args().runs)
    lines = ["| container | slope of d(v_c), v_c >= 2 m/s (s) | d at 5 m/s (cm) | flags |", "|---|---|---|---|"]
    fits = {}
    for tag in ("28cm", "14.6cm"):
        spec = ROOT / "campaigns" / "paper" / f"fig5-container-{tag}.toml"
        df = campaign.results(spec, runs=root)
        if df.empty:
            print(f"{spec.name}: no results yet (run bench/paper_campaigns.py)")
            return 1
        f = slope_above(df)
        fits[tag] = f
        d5 = df[df.v_c == df.v_c.max()].d.iloc[0]
        flags = ",".join(sorted({x for fl in df["flags"] for x in str(fl).split(",") if x and x != "nan"}))
        lines.append(f"| {tag} | {f.text('slope')} | {100 * d5:.2f} | {flags or '-'} |")
    ratio = fits["28cm"]["slope"] / fits["14.6cm"]["slope"]
    err = ratio * np.hypot(fits["28cm"].errors["slope"] / fits["28cm"]["slope"],
                           fits["14.6cm"].errors["slope"] / fits["14.6cm"]["slope"])
    lines.append(f"\nSlope ratio 28 cm / 14.6 cm: {ratio:.2f} +/- {err:.2f} (the paper: ~1.3 for v_c > 2 m/s).")
    text = "\n".join(lines) + "\n"
    benchlib.write_md(benchlib.RESULTS / "container.md", "The container-size effect (Fig. 5)", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
