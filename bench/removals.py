#!/usr/bin/env python3
"""What a scene does not need, removed only with its measured error; and the impactor's representation.

    .venv/bin/python bench/removals.py [--runs DIR] [--level draft]

On the draft level's bed of bench/ladder.py (its campaign at 3 and 5 m/s, seed 1: the ladder's own runs if they
are in the runs folder, else run here first), for the bronze R = 1.91 cm sphere at 3 and 5 m/s, each variant of
the impact deck runs once on 1 core:

* baseline: the draft deck (mesh impactor, early stop at rest, history only);
* no-early-stop: the same run continued to its time cap (what the early stop saves);
* frozen-2.5R / frozen-3.5R: grains farther than 2.5 R (3.5 R) from the axis, or deeper than the
  predicted depth + 1.5 R, frozen and excluded from grain-grain forces;
* snapshots: VTK snapshots every 5 ms (the cost of output nobody asked for);
* particle: the impactor as one large particle instead of a mesh driven by a ghost atom
  (its neighbour bins follow the largest particle).

Writes bench/results/removals.csv and removals.md: core-seconds and the relative change of
d, t_c, a_peak and a_stop against the baseline (another ``--level``, e.g. tiny to try the script in a minute,
writes them in the runs folder's bench-removals/ instead).  Sharing one bed among a campaign's impacts
is measured from the same runs (the bed's cost against its impacts').
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import shutil
import sys
import threading
from pathlib import Path

import pandas as pd
from ladder import level_spec

import benchlib

from campaign.kinds import render as render_files
from campaign.kinds.impact import reduce_impact
from campaign.machine import Machine
from campaign.model.spec import parse_spec
from campaign.outputs.logstats import run_stats
from campaign.plan import make_plan
from campaign.run.attempt import execute_run
from campaign.run.local import run_plan
from campaign.run.process import launch
from campaign.run.tasks import Task, tasks_for
from campaign.rundir.layout import campaign_dir
from campaign.rundir.store import read_json, read_status

ROOT = benchlib.ROOT
QUANT = ("d", "t_c", "a_peak", "a_stop")
OUT = ROOT / "bench" / "results"
SPEEDS = (3.0, 5.0)
VARIANTS_DIR = "bench-removals"


def particle_deck(text: str, params) -> str:
    """The draft deck with the mesh impactor replaced by one large particle of the impactor's size and mass."""
    start = text.index("# the impactor: a surface mesh")
    end = text.index("# history: t, lowest point")
    R, m = params.radius, params.mass
    rho = m / (4.0 / 3.0 * math.pi * R**3)
    block = f"""# the impactor: one large particle (bench variant)
variable z_center equal ${{z_surface}}+{R:.10g}+{params.gap:.10g}
create_atoms 2 single 0.0 0.0 ${{z_center}} units box
group ghost type 2
set group ghost diameter {2 * R:.10g}
set group ghost density {rho:.10g}
velocity ghost set 0.0 0.0 {-params.v_start:.10g} units box
variable fz_contact equal fcm(ghost,z)+mass(ghost)*{params.g_eff:.10g}
variable vz_imp equal vcm(ghost,z)

"""
    text = text[:start] + block + text[end:]
    # the overlap check reads the mesh's contacts: a particle impactor has none (its history's overlap is 0)
    o_start = text.index("compute mesh_contacts")
    o_end = text.index("\n", text.index("variable overlap equal"))
    return text[:o_start] + "variable overlap equal 0.0" + text[o_end:]


def run_variant(name: str, base_task: Task, params, machine, cdir: Path, deck_edit=None) -> dict:
    """One variant of an impact deck, run afresh in <runs>/bench-removals/<name> on the campaign's bed (linked)."""
    rd = cdir.parent / VARIANTS_DIR / name
    shutil.rmtree(rd, ignore_errors=True)
    rd.mkdir(parents=True)
    bed_link = rd.parent / base_task.depends_on
    if not bed_link.exists():
        bed_link.symlink_to(cdir / base_task.depends_on)
    task = Task(name, rd, params, base_task.depends_on)
    if deck_edit is None:
        st = execute_run(task, machine, 1, 0, 7200, threading.Event(), lambda *a: None)
    else:
        # render, edit, run without re-rendering: the runner would overwrite the edit

        for fname, text in render_files(params).items():
            (rd / fname).write_text(deck_edit(text) if fname == "in.impact" else text)
        rc, cls, wall, _ = launch(machine.command("in.impact", 1), rd, 7200, threading.Event())
        if rc != 0:
            raise RuntimeError(f"{name}: exit {rc} ({cls}); see {rd}/stdout.txt")
        reduce_impact(rd, params)
        st = {"state": "done", "wall_time": wall}
    res = read_json(rd / "result.json") or {}
    q = res.get("quantities", {})
    stats = run_stats(rd)
    return {"variant": name, "state": st.get("state"), "core_s": stats["core_seconds"],
            "particle_steps": stats["particle_steps"], "steps": stats["steps"],
            **{k: (q.get(k) if q.get(k) is not None else math.nan) for k in QUANT},
            "flags": ",".join(c["name"] for c in res.get("checks", []))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--level", default="draft", choices=("tiny", "draft", "standard"),
                    help="the level whose deck is varied (default draft: the committed results)")
    args = ap.parse_args()
    root = benchlib.runs_root(args.runs)
    out = OUT if args.level == "draft" else root / VARIANTS_DIR
    machine = Machine.from_env()
    version = machine.version()

    spec = parse_spec(level_spec(args.level, speeds=SPEEDS, seeds=(1,)), source="bench/removals.py")
    plan = make_plan(spec, version)
    run_plan(plan, version, root, machine, jobs=1, wait_lock=True, log=lambda m: print(f"[{args.level}] {m}", flush=True))
    cdir = campaign_dir(spec, root)
    beds, imps = tasks_for(plan, cdir, version, prepare=False)
    if (read_status(beds[0].run_dir) or {}).get("state") != "done":
        raise SystemExit(f"the {args.level} bed did not finish: see {beds[0].run_dir}")
    rows = []
    for task, planned in zip(imps, plan.impacts):
        if planned.case.impactor.id != "bronze-sphere-1.9" or planned.case.v_c not in SPEEDS:
            continue
        p = task.params
        tag = f"v{planned.case.v_c:g}"
        R = p.radius
        z_s = read_json(cdir / p.bed_dir / "bed.json")["z_surface"]
        deep = max(0.0, z_s - planned.scene.predicted_depth - 1.5 * R)
        variants = [
            ("baseline", p, None),
            ("no-early-stop", dataclasses.replace(p, rest_chunks=10**6), None),
            ("frozen-3.5R", dataclasses.replace(p, frozen_beyond=3.5 * R, frozen_below=deep), None),
            ("frozen-2.5R", dataclasses.replace(p, frozen_beyond=2.5 * R, frozen_below=deep), None),
            ("snapshots-5ms", dataclasses.replace(p, dump_every=max(1, int(round(0.005 / p.timestep)))), None),
            ("particle", p, lambda text, p=p: particle_deck(text, p)),
        ]
        base = None
        for name, params, edit in variants:
            row = run_variant(f"{tag}-{name}", task, params, machine, cdir, edit)
            row["case"] = f"bronze-sphere-1.9@{planned.case.v_c:g}"
            if name == "baseline":
                base = row
            for k in QUANT:
                row[f"change_{k}"] = (row[k] - base[k]) / abs(base[k]) if base and base[k] else math.nan
            row["cost_ratio"] = row["core_s"] / base["core_s"] if base and base["core_s"] else math.nan
            rows.append(row)
            print(f"{row['case']} {name}: {row['core_s']:.0f} core-s (x{row['cost_ratio']:.2f}), "
                  + ", ".join(f"{k} {100 * row[f'change_{k}']:+.1f} %" for k in QUANT), flush=True)
    df = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    benchlib.write_csv(out / "removals.csv", df.to_dict("records"))
    # bed sharing: the draft bed against its impacts
    bed_cost = run_stats(beds[0].run_dir)["core_seconds"]
    imp_cost = sum(run_stats(t.run_dir)["core_seconds"] for t in imps)
    lines = ["| case | variant | core-s | cost vs baseline | change d | change t_c | change a_peak | change a_stop | flags |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        lines.append(f"| {r.case} | {r.variant.split('-', 1)[1]} | {r.core_s:.0f} | x{r.cost_ratio:.2f} | "
                     + " | ".join(f"{100 * r[f'change_{k}']:+.1f} %" for k in QUANT) + f" | {r['flags']} |")
    n = len(imps)
    lines.append(f"\nBed sharing (ladder, {args.level}): the bed cost {bed_cost:.0f} core-s, its {n} impacts {imp_cost:.0f} "
                 f"core-s; a bed per impact would cost {n * bed_cost + imp_cost:.0f} core-s instead of "
                 f"{bed_cost + imp_cost:.0f} (x{(n * bed_cost + imp_cost) / (bed_cost + imp_cost):.2f}).")
    benchlib.write_md(out / "removals.md", "What a scene does not need", "\n".join(lines))
    print((out / "removals.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
