#!/usr/bin/env python3
"""What sets the flat disk's collision time at low v_c (the paper's Fig. 6): bed packing and contact stiffness.

    .venv/bin/python bench/disk_packing.py --run     # runs the four campaigns (-j 2), then reports
    .venv/bin/python bench/disk_packing.py           # reports what has run

The four variants of the same draft scene (R = 1 cm bronze disk, 10 g, on glass beads, seed 9):

    poured, 50 MPa   campaigns/paper/fig6-disk.toml       (the built-in campaign)
    poured, 1 GPa    bench/specs/disk-stiff.toml
    dense, 50 MPa    bench/specs/disk-dense.toml          (bed.pour_friction = 0.1)
    dense, 1 GPa     bench/specs/disk-dense-stiff.toml

For each: the bed's bulk density (Table I: 1560 kg/m^3), t_c and d at every v_c, t_c at the lowest v_c
as a fraction of the plateau (mean t_c above 1.5 m/s), the plateau's spread, and the paper's claim
(t_c -> 0 as v_c -> 0 and a plateau above ~1.5 m/s) judged as in campaign/report.py. Writes
bench/results/disk_packing.{csv,md}.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import campaign  # noqa: E402
from campaign.report import disk_claim  # noqa: E402

import pandas as pd  # noqa: E402

VARIANTS = [
    ("poured, 50 MPa", ROOT / "campaigns" / "paper" / "fig6-disk.toml"),
    ("poured, 1 GPa", ROOT / "bench" / "specs" / "disk-stiff.toml"),
    ("dense, 50 MPa", ROOT / "bench" / "specs" / "disk-dense.toml"),
    ("dense, 1 GPa", ROOT / "bench" / "specs" / "disk-dense-stiff.toml"),
]


def bed_density(spec_path: Path) -> float:
    from campaign.plan import make_plan
    from campaign.runner import find_runs_root
    from campaign.spec import load_spec

    spec = load_spec(spec_path)
    plan = make_plan(spec, "any")
    root = find_runs_root(spec_path, None) / spec.name
    for bed in plan.beds:
        for d in root.glob("bed-*/bed.json"):
            meta = json.loads((d.parent / "params.json").read_text())
            if meta["params"].get("pour_friction") == spec.pour_friction and meta["params"]["seed"] == spec.seed:
                return float(json.loads(d.read_text())["bulk_density"])
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="run the four campaigns first (campaign run -j 2)")
    args = ap.parse_args()
    if args.run:
        for label, spec in VARIANTS:
            t = time.time()
            subprocess.run([sys.executable, "-m", "campaign.cli", "run", str(spec), "-j", "2"], check=True, cwd=ROOT)
            print(f"{label}: {(time.time() - t) / 60:.1f} min")
    rows, lines, frames = [], [], {}
    for label, spec in VARIANTS:
        df = campaign.results(spec, write_h5=False)
        if df.empty:
            print(f"{spec.name}: no results yet (run with --run)")
            return 1
        frames[label] = df.sort_values("v_c")
    speeds = sorted(set.intersection(*(set(df.v_c) for df in frames.values())))
    for label, spec in VARIANTS:
        df = frames[label]
        df = df[df.v_c.isin(speeds)]  # the speeds every variant ran, so that the claims compare
        claim = disk_claim(df)
        rho = bed_density(spec)
        for r in df.itertuples():
            rows.append({"variant": label, "spec": str(spec.relative_to(ROOT)), "bed_density": rho, "v_c": r.v_c,
                         "v_c_measured": r.v_c_measured, "t_c": r.t_c, "d": r.d, "a_peak": r.a_peak,
                         "flags": r.flags})
        tcs = " | ".join(f"{1000 * t:.1f}" for t in df.t_c)
        ds = " | ".join(f"{1000 * x:.1f}" for x in df.d)
        lines.append((label, rho, tcs, ds, claim))
    pd.DataFrame(rows).to_csv(ROOT / "bench" / "results" / "disk_packing.csv", index=False)
    head = " | ".join(f"{v:g}" for v in speeds)
    out = ["t_c (ms) at v_c (m/s):", "", f"| variant | bed (kg/m^3) | {head} | lowest / plateau | plateau spread | claim |",
           "|---|---|" + "---|" * len(speeds) + "---|---|---|"]
    for label, rho, tcs, _, c in lines:
        out.append(f"| {label} | {rho:.0f} | {tcs} | {100 * c['ratio']:.0f} % | {100 * c['spread']:.0f} % | {c['verdict']} |")
    out += ["", "d (mm) at the same v_c (negative: the face stopped above the mean free surface, on the proud grains):", "",
            f"| variant | {head} |", "|---|" + "---|" * len(speeds)]
    for label, _, _, ds, _ in lines:
        out.append(f"| {label} | {ds} |")
    text = "\n".join(out) + "\n"
    (ROOT / "bench" / "results" / "disk_packing.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
