#!/usr/bin/env python3
"""How evenly MPI ranks share a reduced bed's grains: `campaign plan`'s estimate against LIGGGHTS' own count.

    .venv/bin/python bench/balance.py [--ranks 2,4,16] [--runs DIR] [--work DIR]
    .venv/bin/python bench/balance.py --time STEPS [--repeats 3] [--ranks 2]

LIGGGHTS 3.8 cuts the box into equal slabs in x and y (the decks' ``processors * * 1``) and has no load balancing,
so a run goes at the pace of the rank that holds the most grains.  A quarter sector puts the bed in one corner of
its box, and a refined bed its fine cup in the corner of that; a bed's run therefore pads its box where no grain
is, so that the equal slabs fall where the grains are (``campaign.kinds.ranks.decomposition``, passed to the deck
as ``-var`` values).  ``campaign.kinds.ranks.rank_balance`` counts the planned grains on each rank's slab (the
zones' heights over a lattice, at each zone's mean density) without running; this script checks it on LIGGGHTS,
on the bed's own box and on the padded one: each case's bed deck, cut after the grains are poured into the
insertion column (their radii those of the settled bed's zones), runs one step on each rank count (oversubscribed
where the ranks outnumber the cores: a count, not a timing) and LIGGGHTS' own ``Nlocal`` line gives the mean and
the busiest rank's grains, against the plan's count over that column (its radius, not the bed's).  Where the runs
folder holds a case's settled bed (its ``bed.dump``), its grains are counted on the same slabs against the plan's
count of the settled bed (what `campaign plan` prints).  Cases: the grain-size axis' R/d 12 bed (a refined
quarter), reduced-rd6's quarter and its whole bed (each its first seed's largest bed up to 150,000 grains).
Writes bench/results/balance.{csv,md}.  With ``--time``: the first case's bed for STEPS steps after its pour on
its own box and on the padded one, in turn, timed (bench/results/balance_time.{csv,md}; the machine idle).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path

import math

import numpy as np
import pandas as pd

import benchlib
import convergence
import refinement

from campaign.kinds.bed import bed_deck_variables, render_bed
from campaign.kinds.ranks import balance_on, decomposition, rank_balance, rank_grid
from campaign.machine import Machine
from campaign.model.spec import parse_spec
from campaign.outputs.bed import read_dump
from campaign.plan import make_plan
from campaign.rundir.identity import Namer
from campaign.rundir.layout import campaign_dir
from campaign.rundir.state import State
from campaign.rundir.store import effective_state

NLOCAL = re.compile(r"^Nlocal:\s+(\S+) ave (\S+) max (\S+) min", re.M)
LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps", re.M)
POURED = 'print "CAMPAIGN inserted'
MAX_GRAINS = 150_000  # the largest bed of a case's first seed up to this many grains is counted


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


def run_deck(deck: str, ranks: int, work: Path, variables: dict | None, pattern: re.Pattern) -> tuple[tuple, float]:
    """LIGGGHTS running ``deck`` in ``work`` on ``ranks`` ranks (with the deck's ``variables``: a bed's run passes
    ``bed_deck_variables``): (the last match of ``pattern`` in what it printed, the whole process' wall seconds)."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "in.bed").write_text(deck)
    m = Machine.from_env()
    t0 = time.perf_counter()
    out = subprocess.run(m.command("in.bed", ranks, variables), cwd=work, env={**os.environ, **m.env()},
                         capture_output=True, text=True, timeout=7200)
    wall = time.perf_counter() - t0
    found = pattern.findall(out.stdout)
    if out.returncode or not found:
        raise SystemExit(f"LIGGGHTS on {ranks} ranks in {work} failed:\n{(out.stdout + out.stderr)[-2000:]}")
    return found[-1], wall


def count(deck: str, ranks: int, work: Path, variables: dict | None = None) -> tuple[float, float]:
    """(mean, most) grains a rank of LIGGGHTS running ``deck`` one step on ``ranks`` ranks."""
    (mean, most, _), _ = run_deck(deck, ranks, work, variables, NLOCAL)
    return float(mean), float(most)


def settled_bed(spec, p, root: Path | None) -> Path | None:
    """The bed.dump of ``p``'s run in ``root``, if that run is done."""
    if root is None:
        return None
    run = campaign_dir(spec, root) / Namer(Machine.from_env().version())(p)
    return run / "bed.dump" if effective_state(run) == State.DONE else None


def measure(ranks: list[int], work: Path, root: Path | None) -> pd.DataFrame:
    rows = []
    for name, data in cases().items():
        spec = parse_spec(data, source="bench/balance.py")
        plan = make_plan(spec, "any")
        p = max((b.params for b in plan.beds if b.params.seed == min(spec.seeds)
                 and b.params.n_grains_estimate <= MAX_GRAINS), key=lambda q: q.n_grains_estimate)
        column = dataclasses.replace(p, bed_radius=p.insert_radius)  # the grains as poured, before they settle
        deck = poured_deck(p)
        dump = settled_bed(spec, p, root)
        grains = read_dump(dump) if dump else None
        for n in ranks:
            cut = decomposition(p, n)
            for padded in (False, True):
                if padded and not cut.padded:
                    continue  # the bed's own box is the best cut: the run passes nothing
                box, grid = (cut.box, cut.grid) if padded else (p.box, rank_grid(p.box, n))
                mean, most = count(deck, n, work / f"{len(rows)}", bed_deck_variables(p, n) if padded else None)
                row = {"case": name, "grains": p.n_grains_estimate, "sector": p.sector, "zones": len(p.zones),
                       "ranks": n, "cut": "padded box" if padded else "own box", "grid": f"{grid[0]}x{grid[1]}x1",
                       "planned": rank_balance(p, n, box, grid), "planned_poured": rank_balance(column, n, box, grid),
                       "poured": mean / most, "busiest_poured": most, "settled": math.nan}
                if grains is not None:
                    g = grains["type"] == 1
                    row["settled"] = balance_on(grains["x"][g], grains["y"][g], np.ones(int(g.sum())), box, grid)
                rows.append(row)
                print(f"{name}: {n} ranks, {row['cut']} ({row['grid']}) planned {row['planned']:.3f} (settled: "
                      f"{row['settled']:.3f}), poured {row['planned_poured']:.3f} (LIGGGHTS {row['poured']:.3f})",
                      flush=True)
    return pd.DataFrame(rows)


def timed(deck: str, ranks: int, work: Path, variables: dict | None) -> tuple[float, float]:
    """(LIGGGHTS' loop seconds of the deck's last run, the whole process' wall seconds) on ``ranks`` ranks."""
    (loop, _, _), wall = run_deck(deck, ranks, work, variables, LOOP)
    return float(loop), wall


def measure_time(steps: int, repeats: int, ranks: int, work: Path) -> pd.DataFrame:
    """The first case's bed, poured then ``steps`` steps of its fall, on ``ranks`` ranks: its own box (LIGGGHTS'
    cut) and the padded box its run passes, in turn (own, padded, own, padded, ...), ``repeats`` pairs."""
    name, data = next(iter(cases().items()))
    p = make_plan(parse_spec(data, source="bench/balance.py"), "any").beds[0].params
    deck = poured_deck(p) + f"run {steps}\n"
    padded = bed_deck_variables(p, ranks)
    rows = []
    for k in range(repeats):
        for cut, variables in (("own box", None), ("padded box", padded)):
            loop, wall = timed(deck, ranks, work / f"t{k}-{cut.split()[0]}", variables)
            rows.append({"case": name, "grains": p.n_grains_estimate, "ranks": ranks, "steps": steps, "pair": k,
                         "cut": cut, "loop_s": loop, "wall_s": wall})
            print(f"{name}: pair {k}, {cut}: loop {loop:.1f} s, wall {wall:.1f} s", flush=True)
    return pd.DataFrame(rows)


def report_time(df: pd.DataFrame) -> str:
    own, pad = (df[df["cut"] == c].set_index("pair") for c in ("own box", "padded box"))
    loop, wall = pad["loop_s"] / own["loop_s"], pad["wall_s"] / own["wall_s"]
    r = df.iloc[0]
    lines = [benchlib.header("What the padded box buys: a bed's steps on its own box and on the padded one"), "",
             f"{r['case']} ({r['grains']:,} grains), poured, then its first {r['steps']:,} steps, on {r['ranks']} "
             f"ranks: LIGGGHTS' own cut of the bed's box and the padded box its run passes "
             f"(`campaign.kinds.ranks.decomposition`: {own['loop_s'].size} pairs in turn, own then padded; loop: "
             "LIGGGHTS' `Loop time` of those steps; wall: the whole process, start-up and pour included).", "",
             "| cut | loop s (median, min-max) | wall s (median) |", "|---|---|---|"]
    for name, d in (("own box", own), ("padded box", pad)):
        lines.append(f"| {name} | {d['loop_s'].median():.1f} ({d['loop_s'].min():.1f}-{d['loop_s'].max():.1f}) | "
                     f"{d['wall_s'].median():.1f} |")
    lines += ["", f"Padded over own, pair by pair: loop {loop.median():.3f} (median; {loop.min():.3f}-{loop.max():.3f}), "
              f"wall {wall.median():.3f} ({wall.min():.3f}-{wall.max():.3f}).", ""]
    return "\n".join(lines)


def _signed(x: float) -> str:
    return f"{x:+.3f}" if round(x, 3) else "0.000"


def report(df: pd.DataFrame) -> str:
    lines = [benchlib.header("How evenly MPI ranks share a bed's grains: the plan against LIGGGHTS"), "",
             "Balance: an even share of the grains over the busiest rank's (1: even; a run goes at the busiest rank's "
             "pace). Planned: `campaign.kinds.ranks.rank_balance`, of the settled bed (what `campaign plan` prints and "
             "the cluster specs' ranks follow) and of the grains as poured into the insertion column (its radius); "
             "LIGGGHTS: its `Nlocal` mean over max once they are poured, one step; settled: the grains of the case's "
             "settled bed (its run's bed.dump, where the runs folder holds it) counted on the same slabs.", "",
             "| case | grains | ranks | cut | grid | planned (settled) | settled bed | planned (poured) | LIGGGHTS (poured) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in df.itertuples():
        settled = "—" if math.isnan(r.settled) else f"{r.settled:.3f}"
        lines.append(f"| {r.case} | {r.grains:,} | {r.ranks} | {r.cut} | {r.grid} | {r.planned:.3f} | {settled} | "
                     f"{r.planned_poured:.3f} | {r.poured:.3f} |")
    poured = (df["planned_poured"] - df["poured"])
    settled = (df["planned"] - df["settled"]).dropna()
    lines += ["", f"Poured: the plan is {_signed(poured.min())} to {_signed(poured.max())} from LIGGGHTS' count (the grid and "
              "its cuts are LIGGGHTS' own; the most ranks, whose slabs are several grains wide, differ most, where the "
              "poured column's edges are not the uniform packing the plan assumes)."
              + (f" Settled: the plan is {_signed(settled.min())} to {_signed(settled.max())} from the settled beds' count "
                 "(the grains the runs step for most of their time)."
                 if len(settled) else " No settled bed of these cases in the runs folder: not counted."), "",
              "A whole bed centred on its box is cut evenly on 2 and 4 ranks; on its own box a quarter sector loads "
              "the rank holding the axis, and a refined quarter's fine cup (a third of its grains in a corner) the "
              "more so. The padded box (the cut a bed's run passes, `campaign.kinds.ranks.decomposition`) puts the "
              "slabs where the grains are; the rule for a cluster's ranks: the most at 0.6 or better by that cut "
              "(bench/benchlib.py submit_lines, the cluster specs' `--ranks-per-run`).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranks", default="2,4,16", help="comma-separated rank counts")
    ap.add_argument("--runs", default=None, help="runs folder holding the cases' settled beds, if any (default "
                    "$CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--work", default=None, help="scratch folder for the decks (default: a temporary one)")
    ap.add_argument("--time", type=int, default=0, metavar="STEPS", help="instead: time the first case's bed for "
                    "STEPS steps on its own box and on the padded one, in turn (bench/results/balance_time.*)")
    ap.add_argument("--repeats", type=int, default=3, help="with --time: pairs (default 3)")
    args = ap.parse_args(argv)
    ranks = [int(n) for n in args.ranks.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        if args.time:
            df = measure_time(args.time, args.repeats, ranks[0], Path(args.work or tmp))
            return benchlib.write_results("balance_time", df, report_time)
        df = measure(ranks, Path(args.work or tmp), benchlib.runs_root(args.runs))
    return benchlib.write_results("balance", df, report)


if __name__ == "__main__":
    raise SystemExit(main())
