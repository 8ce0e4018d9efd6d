#!/usr/bin/env python3
"""What the refined beds' settling rule moves: each zone settled in its own grains' units against the old rule.

    .venv/bin/python bench/settle_rule.py [--runs DIR]

Until commit 4aca7ad a refined bed settled when the mean kinetic energy of all its grains fell below `settle_ke`
m g d of the level's fine grains, so its coarse zone (two thirds of the grains, 8x heavier) had to be 16x quieter
than a homogeneous bed of its own grains; the R/d 12 bed never got there (docs/scene-model.md).  Now each zone
settles below `settle_ke` m g d of its own mean grain.  ``settle_fine_units.csv`` keeps the rows the old rule
measured (the grain-size axis' refined points and the refinement studies' refined variants, copied from
convergence.csv and refinement.csv as they stood at 754b822); this script pairs each with the row the new rule
measured for the same case and seed (convergence.csv, refinement.csv), whose bed is the same pour (the same LIGGGHTS
seeds) stopped at another time, and gives the mean difference over the seeds +/- its standard error, with the
beds' core-seconds.  With ``--runs``: every refined bed settled under the new rule in that runs folder, its
settled step against its minimum (what `campaign plan`'s cost model prices at 2.19x).  Writes
bench/results/settle_rule.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

import benchlib

from campaign.kinds.bed import how_settled

OLD = benchlib.RESULTS / "settle_fine_units.csv"
QUANTITIES = ("d", "t_c", "a_peak", "a_stop")


def point_of(r) -> str:
    """What a row measures, but its seed and speed: a study's point or variant."""
    if r["source"] == "convergence.csv":
        return f"{r['study']} R/d {float(r['value']):g}"
    return f"{r['study']} {r['variant']}"


def current_rows() -> pd.DataFrame:
    """The new rule's rows of the same studies, in settle_fine_units.csv's columns."""
    conv = pd.read_csv(benchlib.RESULTS / "convergence.csv", dtype={"value": str})
    conv = conv[conv.study == "grains-standard"].assign(source="convergence.csv", variant=np.nan)
    ref = pd.read_csv(benchlib.RESULTS / "refinement.csv")
    ref = ref[ref.variant.isin(["quarter-refined", "quarter-refined-narrow"])].assign(source="refinement.csv",
                                                                                      subject=np.nan, value=np.nan)
    return pd.concat([conv, ref], ignore_index=True)


def paired(old: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    """One row a (point, speed, quantity): the new rule's value less the old's over their common seeds, in %."""
    for df in (old, new):
        df["point"] = [point_of(r) for _, r in df.iterrows()]
        df["v"] = df["v_c"].astype(float).round(6)
    both = old.merge(new, on=["point", "v", "seed"], suffixes=("_old", "_new"))
    out = []
    for (point, v), g in both.groupby(["point", "v"]):
        row = {"point": point, "v_c": v, "seeds": len(g),
               "bed_core_s_old": g["bed_core_s_old"].mean(), "bed_core_s_new": g["bed_core_s_new"].mean()}
        for q in QUANTITIES:
            rel = 100.0 * (g[f"{q}_new"] - g[f"{q}_old"]) / g[f"{q}_old"].abs()
            row[q] = rel.mean()
            row[f"{q}_se"] = rel.std(ddof=1) / np.sqrt(len(rel)) if len(rel) > 1 else np.nan
        out.append(row)
    return pd.DataFrame(out)


def fmt(mean: float, se: float) -> str:
    if np.isnan(se):
        return f"{mean:+.1f} %"
    star = " *" if abs(mean) > 2 * se else ""
    return f"{mean:+.1f} +/- {se:.1f} %{star}"


def core(s: float) -> str:
    return "-" if np.isnan(s) else f"{s:,.0f}"




def refined_beds(runs: Path) -> pd.DataFrame:
    """Each refined bed of the new rule under ``runs`` (its zones carry their own threshold) that settled: its
    grains, settled step, minimum steps and core-seconds (LIGGGHTS' loop times)."""
    out = []
    for params_file in sorted(Path(runs).glob("*/bed-*/params.json")):
        p = json.loads(params_file.read_text())["params"]
        if not p.get("zones") or "settle_ke" not in p["zones"][0]:
            continue
        step = how_settled(params_file.parent).get("settled_step")
        if step is None:
            continue
        out.append({"bed": f"{params_file.parent.parent.name}/{params_file.parent.name}",
                    "grains": sum(z["n_grains_estimate"] for z in p["zones"]), "seed": p["seed"],
                    "settled_step": step, "min_steps": p["min_settle_steps"],
                    "core_s": benchlib.cost_of(params_file.parent)["core_seconds"]})
    return pd.DataFrame(out)


def beds_report(beds: pd.DataFrame) -> str:
    if beds.empty:
        return "No refined bed of the new rule has settled in that runs folder."
    lines = ["Refined beds settled under the new rule (the runs folder given), their settled step over their minimum "
             f"(median {(beds.settled_step / beds.min_steps).median():.2f}x over {len(beds)} beds; `campaign plan` "
             "prices 2.19x):", "", "| bed | seed | grains | settled step | / minimum | core-s |", "|---|---|---|---|---|---|"]
    for _, b in beds.sort_values(["grains", "bed"]).iterrows():
        lines.append(f"| {b['bed']} | {b['seed']} | {b['grains']:,} | {b['settled_step']:,} | "
                     f"{b['settled_step'] / b['min_steps']:.2f}x | {b['core_s']:,.0f} |")
    return "\n".join(lines)


def report(table: pd.DataFrame, missing: list[str]) -> str:
    lines = ["Each zone of a refined bed settled in its own grains' units (now) against all its grains in the fine "
             "grains' units (the rows of `settle_fine_units.csv`, measured before commit 4aca7ad): the new value "
             "less the old, in % of the old, mean over the seeds both measured (same pour, same LIGGGHTS seeds: "
             "the bed stopped at another time) +/- the standard error of the paired differences; * beyond two of "
             "them. Beds: the core-seconds of a case's bed, mean over the seeds (old -> new).", "",
             "| point | v_c | seeds | d | t_c | a_peak | a_stop | bed core-s |", "|---|---|---|---|---|---|---|---|"]
    for _, r in (table.sort_values(["point", "v_c"]) if len(table) else table).iterrows():
        cells = [fmt(r[q], r[f"{q}_se"]) for q in QUANTITIES]
        lines.append(f"| {r['point']} | {r['v_c']:g} | {r['seeds']} | " + " | ".join(cells)
                     + f" | {core(r['bed_core_s_old'])} -> {core(r['bed_core_s_new'])} |")
    if table.empty:
        lines.append("| (no case measured under both rules yet) | | | | | | | |")
    if missing:
        lines += ["", "Not measured under the new rule yet: " + ", ".join(missing) + "."]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=None, help="a runs folder whose refined beds to list (their settling steps)")
    args = ap.parse_args()
    old = pd.read_csv(OLD, dtype={"value": str})
    new = current_rows()
    new = new[~new["case_key"].isin(set(old["case_key"]))]  # a row the old rule measured is not the new rule's
    table = paired(old, new)
    have = set(table["point"]) if len(table) else set()
    missing = sorted(set(old["point"]) - have)
    text = report(table, missing)
    if args.runs:
        text += "\n\n" + beds_report(refined_beds(Path(args.runs)))
    benchlib.write_md(benchlib.RESULTS / "settle_rule.md", "The refined beds' settling rule", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
