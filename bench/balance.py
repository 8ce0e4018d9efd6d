#!/usr/bin/env python3
"""How evenly MPI ranks share a reduced bed's grains: `campaign plan`'s estimate against LIGGGHTS' own count.

    .venv/bin/python bench/balance.py [--ranks 2,4,16] [--work DIR]

LIGGGHTS 3.8 cuts the box into equal slabs in x and y (the decks' ``processors * * 1``) and has no load balancing,
so a run goes at the pace of the rank that holds the most grains.  A quarter sector puts the bed in one corner of
its box, and a refined bed its fine cup in the corner of that.  ``campaign.read.cost.rank_balance`` counts the
planned grains on each rank's slab (the zones' heights over a lattice, at each zone's mean density) without
running; this script checks it on LIGGGHTS: each case's bed deck, cut after the grains are poured into the
insertion column (their radii those of the settled bed's zones), runs one step on each rank count (oversubscribed
where the ranks outnumber the cores: a count, not a timing) and LIGGGHTS' own ``Nlocal`` line gives the mean and
the busiest rank's grains.  Cases: the grain-size axis' R/d 12 bed (a refined quarter), reduced-rd6's quarter and
its whole bed (the smaller bed of each).  Writes bench/results/balance.{csv,md}.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import tempfile
from pathlib import Path

import pandas as pd

import benchlib
import convergence
import refinement

from campaign.kinds.bed import render_bed
from campaign.machine import Machine
from campaign.model.spec import parse_spec
from campaign.plan import make_plan
from campaign.read.cost import rank_balance, rank_grid

NLOCAL = re.compile(r"^Nlocal:\s+(\S+) ave (\S+) max (\S+) min", re.M)
POURED = 'print "CAMPAIGN inserted'


def cases() -> dict[str, dict]:
    """name -> the spec (a dict) whose smallest bed is measured."""
    reduced = refinement.STUDIES["reduced-rd6"]
    return {"grains-standard R/d 12 (refined quarter)":
            convergence.point_spec("sphere", convergence.AXES["grains-standard"], 12.0),
            "reduced-rd6 quarter": refinement.variant_spec(reduced, "quarter"),
            "reduced-rd6 full": refinement.variant_spec(reduced, "full")}


def poured_deck(params) -> str:
    """The bed deck up to the grains' pour (its settling cut off)."""
    text = render_bed(params)["in.bed"]
    i = text.index(POURED)
    return text[:text.index("\n", i) + 1]


def count(deck: str, ranks: int, work: Path) -> tuple[float, float]:
    """(mean, most) grains a rank of LIGGGHTS running ``deck`` one step on ``ranks`` ranks."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "in.bed").write_text(deck)
    m = Machine.from_env()
    out = subprocess.run(m.command("in.bed", ranks), cwd=work, env={**os.environ, **m.env()},
                         capture_output=True, text=True, timeout=3600)
    found = NLOCAL.findall(out.stdout)
    if out.returncode or not found:
        raise SystemExit(f"LIGGGHTS on {ranks} ranks in {work} failed:\n{(out.stdout + out.stderr)[-2000:]}")
    mean, most, _ = map(float, found[-1])
    return mean, most


def measure(ranks: list[int], work: Path) -> pd.DataFrame:
    rows = []
    for name, data in cases().items():
        plan = make_plan(parse_spec(data, source="bench/balance.py"), "any")
        p = min((b.params for b in plan.beds), key=lambda q: q.n_grains_estimate)
        deck = poured_deck(p)
        for n in ranks:
            mean, most = count(deck, n, work / f"{len(rows)}")
            px, py = rank_grid(p.box, n)
            rows.append({"case": name, "grains": p.n_grains_estimate, "sector": p.sector, "zones": len(p.zones),
                         "ranks": n, "grid": f"{px}x{py}x1", "planned": rank_balance(p, n),
                         "liggghts": mean / most, "busiest": most})
            print(f"{name}: {n} ranks ({px}x{py}x1) planned {rows[-1]['planned']:.3f}, LIGGGHTS {mean / most:.3f}",
                  flush=True)
    return pd.DataFrame(rows)


def report(df: pd.DataFrame) -> str:
    lines = [benchlib.header("How evenly MPI ranks share a bed's grains: the plan against LIGGGHTS"), "",
             "Balance: an even share of the grains over the busiest rank's (1: even; a run goes at the busiest rank's "
             "pace). Planned: `campaign.read.cost.rank_balance` (what `campaign plan` prints and the cluster specs' "
             "ranks follow); LIGGGHTS: its `Nlocal` mean over max after the pour, one step.", "",
             "| case | grains | ranks | grid | planned | LIGGGHTS | busiest rank's grains |", "|---|---|---|---|---|---|---|"]
    for r in df.itertuples():
        lines.append(f"| {r.case} | {r.grains:,} | {r.ranks} | {r.grid} | {r.planned:.3f} | {r.liggghts:.3f} | "
                     f"{r.busiest:,.0f} |")
    worst = (df["planned"] - df["liggghts"]).abs().max()
    lines += ["", f"The plan's balance is within {worst:.3f} of LIGGGHTS' at every case and rank count. "
              "A whole bed centred on its box is cut evenly on 2 and 4 ranks; a quarter sector loads the rank "
              "holding the axis, and a refined quarter's fine cup (a third of its grains in a corner) the more so: "
              "such beds are worth 2 ranks a run at most, a whole bed 16 (the rule: the most ranks at 0.6 or better; "
              "bench/benchlib.py submit_lines, the cluster specs' `--ranks-per-run`).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--ranks", default="2,4,16", help="comma-separated rank counts")
    ap.add_argument("--work", default=None, help="scratch folder for the decks (default: a temporary one)")
    args = ap.parse_args(argv)
    ranks = [int(n) for n in args.ranks.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        df = measure(ranks, Path(args.work or tmp))
    return benchlib.write_results("balance", df, report)


if __name__ == "__main__":
    raise SystemExit(main())
