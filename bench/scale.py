#!/usr/bin/env python3
"""Speed at scale: plan, status and results of campaigns of 1,000 and 10,000 cases.

    .venv/bin/python bench/scale.py [--sizes 1000,10000] [--repeat 3] [--work DIR]

Each size is a spec (10 impactors x 100 or 1,000 speeds, glass beads, draft).  Timed as a user
runs them, each a fresh `campaign` process (median of --repeat, with peak memory):

* ``plan`` (every run named, costed, its state read) and ``status`` with nothing run yet;
* ``status`` and ``results --csv`` over the same campaign with every run finished: synthetic run
  folders that the tool cannot tell from real ones (params.json as the runner writes it, a real
  history and result from the demo, digests recorded as a done run records them; the bed shared).

Writes bench/results/scale.md (and scale.csv).  Targets (issue "The run store, redesigned"):
plan < 10 s, status < 2 s, results < 10 s at 10,000 cases, memory < 1 GiB.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

import benchlib

from campaign.kinds import kind_of
from campaign.machine import Machine
from campaign.model.spec import load_spec
from campaign.plan import make_plan
from campaign.run.tasks import tasks_for
from campaign.rundir import integrity
from campaign.rundir.layout import campaign_dir
from campaign.rundir.store import write_json, write_status

FIXTURES = benchlib.ROOT / "tests" / "fixtures" / "histories"
HISTORY, FIXTURE_META = FIXTURES / "demo-draft-bronze1.9-v2.txt", FIXTURES / "demo-draft-bronze1.9-v2.json"
IMPACTORS = ["steel-sphere-0.95", "steel-sphere-1.3", "steel-sphere-1.5", "steel-sphere-2.0", "steel-sphere-2.5",
             "bronze-sphere-1.3", "bronze-sphere-1.9", "bronze-sphere-2.6", "nylon-sphere-1.25", "nylon-sphere-1.9"]
TARGETS = {"plan": 10.0, "status": 2.0, "results": 10.0}


def write_spec(folder: Path, n: int) -> Path:
    per = n // len(IMPACTORS)
    v = [round(0.5 + 4.5 * k / per, 5) for k in range(per)]
    path = folder / f"scale-{n}.toml"
    path.write_text(f'name = "scale-{n}"\nfidelity = "draft"\n[bed]\nmaterial = "glass-beads"\n'
                    f'container = "pvc-bucket"\n[sweep]\nimpactor = {json.dumps(IMPACTORS)}\nv_c = {json.dumps(v)}\n')
    return path


def timed(args: list[str], repeat: int) -> dict:
    """Median wall time and peak memory of ``campaign ARGS`` in fresh processes."""
    walls, mem = [], []
    for _ in range(repeat):
        p = subprocess.run(["/usr/bin/time", "-f", "%e %M", str(Path(sys.executable).parent / "campaign"), *args],
                           capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"campaign {' '.join(args)} failed: {p.stderr.strip()[-400:]}")
        wall, kb = p.stderr.strip().splitlines()[-1].split()
        walls.append(float(wall))
        mem.append(int(kb) / 1024)
    return {"wall_s": statistics.median(walls), "all_s": walls, "peak_mib": max(mem)}


def finish_synthetically(spec_path: Path, root: Path) -> int:
    """Every run of the spec made a done run folder, as the runner leaves one."""
    spec = load_spec(spec_path)
    version = Machine.from_env().version()
    cdir = campaign_dir(spec, root)
    beds, impacts = tasks_for(make_plan(spec, version), cdir, version)
    fixture = json.loads(FIXTURE_META.read_text())
    bed_json = {"z_surface": fixture["z_surface"], "bulk_density": 1521.0, "n_grains": 26984, "d_min": 0.00353,
                "phi_bulk": 0.6}
    result = {"quantities": {"d": fixture["expected"]["d"], "t_c": fixture["expected"]["t_c"], "a_peak": 150.0,
                             "a_stop": 20.0, "v_c_measured": 2.0, "arrested": True, "impacted": True},
              "checks": [], "z_surface": fixture["z_surface"], "bed_bulk_density": 1521.0, "n_grains": 26984,
              "post_version": __import__("campaign.kinds.impact", fromlist=["POST_VERSION"]).POST_VERSION}
    for t in beds:
        write_json(t.run_dir / "bed.json", bed_json)
        for name in ("bed.restart", "bed.dump", "surface.in", "stdout.txt", "in.bed"):
            (t.run_dir / name).write_text("synthetic\n")
        _done(t, ("in.bed",), {"bed": bed_json})
    # what reduce_impact returns is what the runner puts in a done impact's status
    summary = {"quantities": result["quantities"], "flags": [], "checks": [], "post_version": result["post_version"]}
    for t in impacts:
        shutil.copyfile(HISTORY, t.run_dir / "history.txt")
        write_json(t.run_dir / "result.json", result)
        for name in ("stdout.txt", "in.impact", "impactor.stl"):
            (t.run_dir / name).write_text("synthetic\n")
        _done(t, ("in.impact", "impactor.stl"), summary)
    return len(beds) + len(impacts)


def _done(task, rendered, summary):
    digests = integrity.record(task.run_dir, integrity.names_to_record(kind_of(task.params), rendered))
    write_status(task.run_dir, "done", wall_time=60.0, finished=time.time(), digests=digests, attempts=[], **summary)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1000,10000")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", default="/tmp/campaign-scale", help="scratch folder (removed first)")
    args = ap.parse_args()
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    (work / "runs").mkdir(parents=True)
    rows = []
    for n in (int(x) for x in args.sizes.split(",")):
        spec = write_spec(work, n)
        common = [str(spec), "--runs", str(work / "runs")]
        rows.append({"cases": n, "command": "plan", "runs": "pending", **timed(["plan", *common], args.repeat)})
        rows.append({"cases": n, "command": "status", "runs": "pending", **timed(["status", *common], args.repeat)})
        t0 = time.time()
        made = finish_synthetically(spec, work / "runs")
        print(f"{n} cases: {made} synthetic done runs in {time.time() - t0:.0f} s", flush=True)
        rows.append({"cases": n, "command": "status", "runs": "done", **timed(["status", *common], args.repeat)})
        rows.append({"cases": n, "command": "results", "runs": "done",
                     **timed(["results", *common, "--csv", str(work / f"out-{n}.csv")], args.repeat)})
        rows[-1]["rows"] = len(pd.read_csv(work / f"out-{n}.csv"))
        for r in rows[-4:]:
            print(r, flush=True)
    prov = benchlib.provenance()
    df = pd.DataFrame([{**r, "all_s": " ".join(f"{x:.2f}" for x in r["all_s"]), **prov} for r in rows])
    benchlib.RESULTS.mkdir(parents=True, exist_ok=True)
    df.to_csv(benchlib.RESULTS / "scale.csv", index=False)
    lines = [benchlib.header("Speed at scale"),
             f"Fresh `campaign` processes, median of {args.repeat} (each listed), peak resident memory; "
             "finished runs are synthetic folders as the runner leaves them (real demo history, digests recorded), "
             "so `results` verifies and reads 10,000 real-sized histories (110 kB each).\n",
             "| cases | command | runs | wall (s, median) | each (s) | peak memory (MiB) | target (s) | within |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        target = TARGETS[r["command"]]
        ok = r["wall_s"] <= target and r["peak_mib"] <= 1024
        lines.append(f"| {r['cases']} | {r['command']} | {r['runs']} | {r['wall_s']:.2f} | "
                     f"{' '.join(f'{x:.2f}' for x in r['all_s'])} | {r['peak_mib']:.0f} | {target:g} | "
                     f"{'yes' if ok else 'no'} |")
    (benchlib.RESULTS / "scale.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
