#!/usr/bin/env python3
"""Angle of repose and bulk density of the four materials, measured with LIGGGHTS, beside Table I.

    .venv/bin/python bench/repose.py [--calibrate] [MATERIAL ...]

Each material's pile deck (campaign/pile.py) runs on 1 core: the settled column gives the bulk
density, the collapsed pile the angle of repose.  With --calibrate, the rolling friction is
bisected until the angle is within 1.5 degrees of Table I (the value to put in the catalogue).
Prints the comparison and writes bench/results/repose.md (and repose.csv).
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import threading

import benchlib

from campaign.kinds import identify
from campaign.kinds.pile import pile_params
from campaign.machine import Machine
from campaign.model import catalog
from campaign.run.attempt import execute_run
from campaign.run.tasks import Task
from campaign.rundir.store import read_json

ROOT = benchlib.ROOT

RUNS = ROOT / "runs" / "bench-repose"


def measure(mat, machine, version) -> dict:
    params = pile_params(mat)
    digest, _ = identify(params, version)
    rd = RUNS / f"pile-{mat.id}-{digest[:12]}"
    if not (rd / "pile.json").exists():
        shutil.rmtree(rd, ignore_errors=True)
        rd.mkdir(parents=True)
        st = execute_run(Task(rd.name, rd, params), machine, 1, 1, 3600,
                         threading.Event(), lambda *a: None)
        if st.get("state") != "done":
            raise RuntimeError(f"{mat.id}: {st.get('reason')} {st.get('lines')}")
    return read_json(rd / "pile.json")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("materials", nargs="*")
    ap.add_argument("--calibrate", action="store_true")
    args = ap.parse_args()
    machine = Machine.from_env()
    version = machine.version()
    rows = []
    for mid in args.materials or list(catalog.MATERIALS):
        mat = catalog.MATERIALS[mid]
        res = measure(mat, machine, version)
        if args.calibrate:
            lo, hi = 0.0, 0.6
            for _ in range(6):
                if abs(res["angle_deg"] - mat.repose_deg) <= 1.5:
                    break
                if res["angle_deg"] < mat.repose_deg:
                    lo = mat.rolling_friction
                else:
                    hi = mat.rolling_friction
                mat = dataclasses.replace(mat, rolling_friction=round(0.5 * (lo + hi), 3))
                res = measure(mat, machine, version)
                print(f"  {mid}: rolling friction {mat.rolling_friction} -> {res['angle_deg']:.1f} deg", flush=True)
        row = {"material": mid, "rolling_friction": mat.rolling_friction, "friction": mat.friction,
               "angle_deg": res["angle_deg"], "table_angle_deg": mat.repose_deg,
               "angle_error_deg": res["angle_deg"] - mat.repose_deg,
               "bulk_density": res["bulk_density"], "table_bulk_density": mat.bulk_density,
               "bulk_error_pct": 100 * (res["bulk_density"] / mat.bulk_density - 1), "grains": res["n_grains"]}
        rows.append(row)
        print(f"{mid}: angle {row['angle_deg']:.1f} deg (Table I {mat.repose_deg:g}, {row['angle_error_deg']:+.1f}); "
              f"bulk density {row['bulk_density']:.0f} kg/m^3 (Table I {mat.bulk_density:g}, {row['bulk_error_pct']:+.1f} %)",
              flush=True)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    benchlib.write_csv(out / "repose.csv", rows)
    lines = ["| material | sliding / rolling friction | angle of repose | Table I | bulk density (kg/m^3) | Table I | within 3 deg and 5 % |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = abs(r["angle_error_deg"]) <= 3 and abs(r["bulk_error_pct"]) <= 5
        lines.append(f"| {r['material']} | {r['friction']:g} / {r['rolling_friction']:g} | {r['angle_deg']:.1f} deg | "
                     f"{r['table_angle_deg']:g} deg | {r['bulk_density']:.0f} | {r['table_bulk_density']:g} | "
                     f"{'yes' if ok else 'no'} |")
    benchlib.write_md(out / "repose.md", "Angle of repose and bulk density", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
