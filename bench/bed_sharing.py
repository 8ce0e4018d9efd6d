#!/usr/bin/env python3
"""How many beds a campaign should settle: the plan's cost of the shipped campaigns against ``[bed] share_ratio``.

    .venv/bin/python bench/bed_sharing.py [--ratios 1e12,4,2,1.5,1]

Cases of one grain size and seed may share a bed.  One bed for all (ratio 1e12) settles once but
sizes every impact for the deepest case; a bed each (ratio 1) sizes every impact for itself but
settles a bed per case.  For each ratio this plans every campaign of campaigns/ and sums the plan's
own estimates (particle-steps over the machine's measured throughput, campaign/machine.py):
an estimate, checked against the demo's measured time in the README.  Writes
bench/results/bed_sharing.md (and .csv).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import benchlib

from campaign.machine import Machine
from campaign.model.spec import load_spec
from campaign.plan import make_plan
from campaign.read.cost import run_costs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ratios", default="1e12,4,2,1.5,1")
    args = ap.parse_args()

    ratios = [float(r) for r in args.ratios.split(",")]
    specs = sorted((benchlib.ROOT / "campaigns" / "paper").glob("*.toml")) + [benchlib.ROOT / "campaigns" / "demo.toml"]
    rows = []
    for path in specs:
        spec = load_spec(path)
        for r in ratios:
            plan = make_plan(replace(spec, bed_share_ratio=r), "unknown")
            costs = run_costs(plan, Machine())
            bed_s = sum(c for p, c, _, _ in costs if p.kind == "bed")
            imp_s = sum(c for p, c, _, _ in costs if p.kind == "impact")
            rows.append({"campaign": path.stem, "ratio": r, "beds": len(plan.beds), "impacts": len(plan.impacts),
                         "bed_core_s": bed_s, "impact_core_s": imp_s, "core_s": bed_s + imp_s})
    benchlib.write_csv(benchlib.RESULTS / "bed_sharing.csv", rows)
    head = "| campaign | " + " | ".join(f"ratio {r:g}" for r in ratios) + " |"
    lines = ["Estimated core-seconds of each campaign (beds + impacts; number of beds) at each `[bed] share_ratio`; "
             "the cheapest marked.\n", head, "|" + "---|" * (len(ratios) + 1)]
    totals = {r: 0.0 for r in ratios}
    for path in specs:
        mine = [x for x in rows if x["campaign"] == path.stem]
        best = min(x["core_s"] for x in mine)
        cells = [f"{'**' if x['core_s'] == best else ''}{x['core_s']:,.0f}{'**' if x['core_s'] == best else ''} "
                 f"({x['beds']})" for x in mine]
        for x in mine:
            totals[x["ratio"]] += x["core_s"]
        lines.append(f"| {path.stem} | " + " | ".join(cells) + " |")
    lines.append("| **all** | " + " | ".join(f"{totals[r]:,.0f} ({totals[r] / totals[ratios[0]]:.2f}x)" for r in ratios) + " |")
    benchlib.write_md(benchlib.RESULTS / "bed_sharing.md", "How many beds: cost against the bed-sharing ratio",
                      "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
