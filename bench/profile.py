#!/usr/bin/env python3
"""Where a run's time goes: LIGGGHTS' own timing breakdown of a campaign's bed and impacts, against the bare limit.

    .venv/bin/python bench/profile.py [--spec campaigns/demo.toml] [--bed 0] [--speeds 1,5] [--steps 4000]
                                      [--ranks 1] [--repeat 3] [--variants "as rendered,skin x0.5"]
                                      [--scratch DIR [--reuse-bed]]

For one bed of the spec's plan (``--bed``: its index, smallest first) and its impacts at ``--speeds``, the decks
exactly as the runner renders them are run by LIGGGHTS itself in a scratch folder, with one change: every
``run ... post no`` prints its timing breakdown (``post yes``), which changes what is printed, not what is
computed.  LIGGGHTS 3.8 splits a run's loop time into Pair (grain-grain contacts), Neigh (neighbour lists), Comm,
Outpt and Other (every fix: walls, the impactor's mesh and its contacts, integration, checks, averages).

* the bed, settled as the runner settles it (its loop time, and the process's wall time: start-up and the
  writing of its restart and dump are the difference);
* each impact for its first ``--steps`` steps (contact and penetration, the expensive part), as rendered, and
  variants with one piece removed or changed, same steps: no snapshots, no overlap compute, no step check,
  a coarser impactor mesh, a smaller and a larger skin, 2 MPI ranks;
* the bare limit: the settled bed stepped ``--steps`` with the impact's contacts, gravity, the walls and
  ``nve/sphere`` only, no impactor and no output: the ratio to beat.

Throughput is particle-steps per core-second (atoms x steps / (loop time x ranks)).  With ``--repeat N`` every
impact variant and the bare limit (on 1 and on 2 ranks) run N times in turn, and the report gives medians, each
ratio to the bare limit taken within its repeat (single runs on a shared machine differ by ~20 %).  Run it on an
idle machine.  Writes bench/results/profile.md and profile.csv (every repeat's row).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import pandas as pd

import benchlib

from campaign.kinds import kind_of
from campaign.machine import Machine
from campaign.model.spec import load_spec
from campaign.plan import make_plan

PARTS = ("Pair", "Neigh", "Comm", "Outpt", "Other")
LOOP_RE = re.compile(r"^Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
PART_RE = re.compile(r"^(Pair|Neigh|Comm|Outpt|Other)\s+time \(%\) = ([\d.eE+-]+)", re.M)


def breakdown(text: str) -> dict:
    """Loop time, steps, particle-steps and each part's seconds, summed over every run of a LIGGGHTS log."""
    out = {"loop": 0.0, "core": 0.0, "steps": 0, "psteps": 0.0, **{p: 0.0 for p in PARTS}}
    for m in LOOP_RE.finditer(text):
        t, procs, n, atoms = float(m[1]), int(m[2]), int(m[3]), int(m[4])
        out["loop"] += t
        out["core"] += t * procs
        out["steps"] += n
        out["psteps"] += n * atoms
    for m in PART_RE.finditer(text):
        out[m[1]] += float(m[2])
    out["throughput"] = out["psteps"] / out["core"] if out["core"] > 0 else math.nan
    return out


def run_deck(folder: Path, deck: str, machine: Machine, ranks: int) -> dict:
    """Run ``deck`` in ``folder`` with LIGGGHTS; its breakdown and the process's wall time."""
    t0 = time.perf_counter()
    p = subprocess.run(machine.command(deck, ranks), cwd=folder, capture_output=True, text=True,
                       env={**os.environ, **machine.env()})
    wall = time.perf_counter() - t0
    (folder / "stdout.txt").write_text(p.stdout + p.stderr)
    if p.returncode != 0:
        raise SystemExit(f"{folder / deck}: LIGGGHTS exit {p.returncode}: {(p.stdout + p.stderr)[-800:]}")
    return {**breakdown(p.stdout), "wall": wall}


def timed(text: str) -> str:
    """The deck with every run's timing breakdown printed (``post no`` -> ``post yes``)."""
    return text.replace(" post no", " post yes")


def cut_impact(text: str, steps: int, chunk: int) -> str:
    """The impact deck stopped after ``steps`` steps of its impact loop (its first chunks, at contact)."""
    n = max(1, math.ceil(steps / chunk))
    return re.sub(r"^variable k loop \d+$", f"variable k loop {n}", text, count=1, flags=re.M)


def without(text: str, *patterns: str) -> str:
    return "\n".join(ln for ln in text.splitlines() if not any(re.match(p, ln) for p in patterns)) + "\n"


def impact_variants(params) -> dict[str, tuple[object, callable]]:
    """{name: (params, deck edit)}: the deck as rendered, and with one piece removed or changed."""
    same = params
    return {
        "as rendered": (same, lambda t: t),
        "no snapshots": (dataclasses.replace(params, dump_every=0), lambda t: t),
        "no overlap compute": (same, lambda t: without(t, r"compute (mesh_contacts|overlap_max) ")
                               .replace("variable overlap equal (c_overlap_max>0.0)*c_overlap_max",
                                        "variable overlap equal 0.0")),
        "no step check": (same, lambda t: without(t, r"fix ts_check ")
                          .replace("variable dt_r equal f_ts_check[1]", "variable dt_r equal 0.0")
                          .replace("variable dt_h equal f_ts_check[2]", "variable dt_h equal 0.0")),
        f"mesh level {max(1, params.mesh_level - 1)}": (
            dataclasses.replace(params, mesh_level=max(1, params.mesh_level - 1)), lambda t: t),
        "skin x0.5": (dataclasses.replace(params, skin=0.5 * params.skin), lambda t: t),
        "skin x1.5": (dataclasses.replace(params, skin=1.5 * params.skin), lambda t: t),
    }


def bare_deck(impact_deck: str, steps: int) -> str:
    """The impact deck up to its integrator (the settled bed, the contacts, gravity, walls), then ``steps`` steps."""
    lines = impact_deck.splitlines()
    end = next(k for k, ln in enumerate(lines) if ln.startswith("fix integr all nve/sphere"))
    return "\n".join(lines[:end + 1] + ["thermo 1000000", f"run {steps}"]) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(benchlib.ROOT / "campaigns" / "demo.toml"))
    ap.add_argument("--bed", type=int, default=0, help="which bed of the plan, by size (0: the smallest)")
    ap.add_argument("--speeds", default="1,5", help="the impacts of that bed to profile, by v_c")
    ap.add_argument("--steps", type=int, default=4000, help="steps of each impact (and of the bare limit)")
    ap.add_argument("--ranks", type=int, default=1, help="MPI ranks of each impact (and of the bare limit)")
    ap.add_argument("--bed-ranks", type=int, default=2, help="MPI ranks of the bed (alone, it may take every core)")
    ap.add_argument("--scratch", default=None, help="folder for the runs (default: a temporary one, removed)")
    ap.add_argument("--repeat", type=int, default=1, help="every impact variant and bare limit this many times, in turn")
    ap.add_argument("--variants", default=None, help="the impact variants to run, comma-separated (default: all)")
    ap.add_argument("--reuse-bed", action="store_true", help="a bed settled in --scratch before is used again")
    ap.add_argument("--out", default="profile", help="the results' name: bench/results/OUT.md and OUT.csv")
    ap.add_argument("--from-csv", action="store_true", help="only write profile.md again from profile.csv (the "
                    "options must be those that made it)")
    args = ap.parse_args()
    if args.from_csv:
        return from_csv(args)
    machine = Machine.from_env()
    spec = load_spec(args.spec)
    plan = make_plan(spec, machine.version())
    beds = sorted(plan.beds, key=lambda b: b.params.n_grains_estimate)
    bed = beds[args.bed]
    speeds = [float(v) for v in args.speeds.split(",")]
    impacts = [plan.impacts[k] for k in bed.impacts if any(abs(plan.impacts[k].case.v_c - v) < 1e-9 for v in speeds)]
    wanted = None if args.variants is None else {v.strip() for v in args.variants.split(",")}
    scratch = Path(args.scratch or tempfile.mkdtemp(prefix="profile-"))
    rows = []
    try:
        bdir = scratch / "bed"
        bk = kind_of(bed.params)
        if args.reuse_bed and (bdir / "bed.restart").exists() and (bdir / "stdout.txt").exists():
            r = {**breakdown((bdir / "stdout.txt").read_text()), "wall": math.nan}
        else:
            bdir.mkdir(parents=True, exist_ok=True)
            for name, text in bk.render(bed.params).items():
                (bdir / name).write_text(timed(text) if name == bk.deck else text)
            r = run_deck(bdir, bk.deck, machine, args.bed_ranks)
            bk.reduce(bdir, bed.params)
        rows.append({"repeat": 0, "run": "bed", "variant": "as rendered (settled)", "ranks": args.bed_ranks, **r})
        print(rows[-1], flush=True)
        for rep in range(args.repeat):
            for imp in impacts:
                rows += profile_impact(imp, rep, wanted, scratch, machine, args)
    finally:
        if not args.scratch:
            shutil.rmtree(scratch, ignore_errors=True)
    benchlib.write_csv(benchlib.RESULTS / f"{args.out}.csv", [{**r, **benchlib.provenance()} for r in rows])
    benchlib.write_md(benchlib.RESULTS / f"{args.out}.md", "Where a run's time goes", report(rows, spec, bed, args))
    print((benchlib.RESULTS / f"{args.out}.md").read_text())
    return 0


def from_csv(args) -> int:
    df = pd.read_csv(benchlib.RESULTS / f"{args.out}.csv")
    rows = [{k: v for k, v in r.items() if k in ("repeat", "run", "variant", "ranks", "loop", "wall", "psteps",
                                                  "throughput", *PARTS)} for r in df.to_dict("records")]
    spec = load_spec(args.spec)
    plan = make_plan(spec, "unknown")
    bed = sorted(plan.beds, key=lambda b: b.params.n_grains_estimate)[args.bed]
    first = df.iloc[0]
    text = (f"# Where a run's time goes\n\nMade by `.venv/bin/python {first['command']}` at commit "
            f"`{first['commit'][:12]}` on {first['host']}, {first['liggghts']}, {first['date']} (this page written "
            "again from its profile.csv by `bench/profile.py --from-csv`).\n\n" + report(rows, spec, bed, args))
    (benchlib.RESULTS / f"{args.out}.md").write_text(text)
    print(text)
    return 0


def profile_impact(imp, rep: int, wanted, scratch: Path, machine: Machine, args) -> list[dict]:
    """One repeat of one impact: its variants, then the bare limit on every rank count they used."""
    ik = kind_of(imp.params)
    tag = f"impact v_c {imp.case.v_c:g}"
    rows, rank_counts = [], set()
    for variant, (params, edit) in impact_variants(imp.params).items():
        if wanted is not None and variant not in wanted:
            continue
        for ranks in ((args.ranks, 2) if variant == "as rendered" and args.ranks == 1 else (args.ranks,)):
            rank_counts.add(ranks)
            idir = scratch / f"impact-{imp.case.v_c:g}-{re.sub(r'[^a-z0-9]+', '-', variant)}-{ranks}"
            if idir.exists():
                shutil.rmtree(idir)
            idir.mkdir()
            for name, text in ik.render(dataclasses.replace(params, bed_dir="bed")).items():
                if name == ik.deck:
                    text = edit(cut_impact(timed(text), args.steps, params.chunk_steps))
                (idir / name).write_text(text)
            ik.before_run and ik.before_run(idir, params)
            r = run_deck(idir, ik.deck, machine, ranks)
            rows.append({"repeat": rep, "run": tag, "variant": variant, "ranks": ranks, **r})
            print(rows[-1], flush=True)
    text = ik.render(dataclasses.replace(imp.params, bed_dir="bed"))[ik.deck]
    for ranks in sorted(rank_counts | {args.bed_ranks}):
        bare = scratch / f"bare-{imp.case.v_c:g}-{ranks}"
        bare.mkdir(exist_ok=True)
        (bare / "in.bare").write_text(bare_deck(text, args.steps))
        r = run_deck(bare, "in.bare", machine, ranks)
        rows.append({"repeat": rep, "run": tag, "variant": BARE, "ranks": ranks, **r})
        print(rows[-1], flush=True)
    return rows


BARE = "bare limit (settled bed, walls, no impactor, no output)"


def report(rows: list[dict], spec, bed, args) -> str:
    """Medians over the repeats; each row's ratio to the bare limit of the same impact, ranks and repeat."""
    lines = [f"Campaign `{spec.name}` ({spec.fidelity}), its bed {args.bed} by size ({bed.params.n_grains_estimate:,} "
             f"grains planned) and its impacts at v_c = {args.speeds} m/s, each impact for its first {args.steps} "
             f"steps; {args.repeat} repeat(s) in turn, medians (the bed settled once). LIGGGHTS' own breakdown of the "
             "loop time (Other: every fix, i.e. the walls, the impactor's mesh and its contacts, integration, checks "
             "and averages); wall: the whole process (start-up, restart read, setup, output written). vs bare: the "
             "ratio of throughputs to the bare limit of the same grains on the same ranks, within each repeat (the "
             "bed, settled once, against the median bare limit of its first impact on its ranks).\n",
             "| run | variant | ranks | repeats | atoms x steps | loop s | wall s | particle-steps / core-s | vs bare "
             "(median, min-max) | " + " | ".join(f"{p} %" for p in PARTS) + " |",
             "|---|---|---|---|---|---|---|---|---|" + "---|" * len(PARTS)]
    bare = {(r["run"], r["ranks"], r["repeat"]): r["throughput"] for r in rows if r["variant"] == BARE}
    first = next((r["run"] for r in rows if r["variant"] == BARE), None)
    for r in rows:  # the bed settled once: against the median of its first impact's bare limits on its ranks
        if r["run"] == "bed":
            of = [b for (run, ranks, _), b in bare.items() if run == first and ranks == r["ranks"]]
            if of:
                bare[("bed", r["ranks"], r["repeat"])] = statistics.median(of)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["run"], r["variant"], r["ranks"]), []).append(r)
    for (run, variant, ranks), rs in groups.items():
        ratios = [r["throughput"] / b for r in rs if (b := bare.get((run, ranks, r["repeat"]))) is not None]
        med = {k: statistics.median(r[k] for r in rs) for k in ("psteps", "loop", "wall", "throughput")}
        broken = med["loop"] and any(sum(r[p] for p in PARTS) > 0 for r in rs)  # a log of `post no` runs has none
        parts = [statistics.median(100 * r[p] / r["loop"] for r in rs) if broken else math.nan for p in PARTS]
        ratio = (f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})" if ratios else "-")
        lines.append(f"| {run} | {variant} | {ranks} | {len(rs)} | {med['psteps']:.3g} | {med['loop']:.1f} | "
                     f"{med['wall']:.1f} | {med['throughput']:.3g} | {ratio} | "
                     + " | ".join(f"{x:.1f}" if math.isfinite(x) else "-" for x in parts) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
