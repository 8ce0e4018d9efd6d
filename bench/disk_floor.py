#!/usr/bin/env python3
"""What sets the flat disk's collision time at low v_c (the paper's Fig. 6): packing, stiffness, grain size.

    .venv/bin/python bench/disk_floor.py --run     # runs the campaigns below (-j 2), then reports
    .venv/bin/python bench/disk_floor.py           # reports what has run

The paper: a disk's t_c rises from ~0 at low v_c to a plateau above ~1.5 m/s. At the draft level the
DEM disk's t_c has a floor of ~10-25 ms at 0.15-0.6 m/s. Two studies of the same draft scene (R = 1 cm
bronze disk, 10 g, on glass beads, seed 9):

1. packing and contact stiffness, at every speed:
    poured, 50 MPa   campaigns/paper/fig6-disk.toml       (the built-in campaign)
    poured, 1 GPa    bench/specs/disk-stiff.toml          (DEM modulus 20x)
    dense, 50 MPa    bench/specs/disk-dense.toml          (bed.pour_friction = 0.1: Table I's density)
    dense, 1 GPa     bench/specs/disk-dense-stiff.toml
   For each: the bed's bulk density (Table I: 1560 kg/m^3), t_c and d at the speeds all four ran, t_c
   at the lowest v_c as a fraction of the plateau (mean t_c above 1.5 m/s), the plateau's spread and
   the paper's claim judged as in campaign/science/verdicts.py (disk_claim).
2. grain size, at 0.15, 0.3, 0.6 m/s: [scene] r_over_d = 4.5 (draft), 6.75, 9
   (bench/specs/disk-grains-{4p5,6p75,9}.toml; a shallower bed, 3.9 cm, for these speeds): the floor
   (median t_c over the three speeds) against grains across the face, a power law through it, and
   where that law puts the floor at the paper's 0.25-0.42 mm beads (60 across the 2 cm face).

3. bed strength, at 0.15, 0.3, 0.6 m/s: the grains' friction and rolling friction (the catalogue's
   0.5 and 0.2, calibrated to the 23 deg repose; 0.3 and 0.05; 0.5 and 0), with t50 (half the speed
   lost) and the bed's support, mean F / m g from t50 to arrest (bench/specs/disk-f03r005.toml,
   disk-roll0.toml).

Writes bench/results/disk_floor.{csv,md}.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import benchlib

import campaign
from campaign.model.spec import load_spec
from campaign.rundir.layout import find_runs_root
from campaign.science.verdicts import disk_claim

ROOT = benchlib.ROOT

SPECS = ROOT / "bench" / "specs"
VARIANTS = [
    ("poured, 50 MPa", ROOT / "campaigns" / "paper" / "fig6-disk.toml"),
    ("poured, 1 GPa", SPECS / "disk-stiff.toml"),
    ("dense, 50 MPa", SPECS / "disk-dense.toml"),
    ("dense, 1 GPa", SPECS / "disk-dense-stiff.toml"),
]
GRAINS = [(4.5, SPECS / "disk-grains-4p5.toml"), (6.75, SPECS / "disk-grains-6p75.toml"),
          (9.0, SPECS / "disk-grains-9.toml")]
STRENGTH = [("friction 0.5, rolling 0.2 (the catalogue's)", SPECS / "disk-grains-4p5.toml"),
            ("friction 0.3, rolling 0.05", SPECS / "disk-f03r005.toml"),
            ("friction 0.5, rolling 0", SPECS / "disk-roll0.toml")]
PAPER_ACROSS = 0.02 / 0.335e-3  # the disk's 2 cm face over the mean bead diameter


def phases(spec_path: Path, run: str, mass: float, g: float) -> dict:
    """From a run's history: the time to lose half the speed (t50) and the mean contact force over
    weight from then to arrest (the bed's support while the disk creeps to rest)."""
    rd = find_runs_root(spec_path, None) / load_spec(spec_path).name / run
    h = np.loadtxt(rd / "history.txt")
    q = json.loads((rd / "result.json").read_text())["quantities"]
    t, v, F = h[:, 0], h[:, 2], h[:, 3]
    after = t >= q["t_impact"]
    k50 = np.nonzero(after & (np.abs(v) < 0.5 * abs(q["v_c_measured"])))[0]
    if not len(k50):
        return {"t50": float("nan"), "support": float("nan")}
    t50 = t[k50[0]]
    win = (t >= t50) & (t <= q["t_arrest"])
    return {"t50": t50 - q["t_impact"], "support": float(F[win].mean() / (mass * g)) if win.any() else float("nan")}


def bed_density(spec_path: Path, df: pd.DataFrame) -> float:
    """Bulk density of the bed the campaign's impacts (``df``, from campaign.results) restarted from."""
    root = find_runs_root(spec_path, None) / load_spec(spec_path).name
    run = json.loads((root / df.run.iloc[0] / "params.json").read_text())
    return float(json.loads((root / run["params"]["bed_dir"] / "bed.json").read_text())["bulk_density"])


def run_all() -> None:
    for _, spec in VARIANTS + [(None, s) for _, s in GRAINS] + STRENGTH[1:]:
        t = time.time()
        subprocess.run([sys.executable, "-m", "campaign.cli", "run", str(spec), "-j", "2"], check=True, cwd=ROOT)
        print(f"{spec.name}: {(time.time() - t) / 60:.1f} min")


def load(spec: Path) -> pd.DataFrame | None:
    """The campaign's results sorted by v_c, or None (and a message) if nothing has run."""
    df = campaign.results(spec)
    if df.empty:
        print(f"{spec.relative_to(ROOT)}: no results yet (run with --run)")
        return None
    return df.sort_values("v_c")


def add_rows(rows: list, study: str, label: str, spec: Path, df: pd.DataFrame, rho: float, extra=None) -> None:
    """One CSV row a run; ``extra`` (a list of dicts, one a run) adds columns."""
    for k, r in enumerate(df.itertuples()):
        rows.append({"study": study, "variant": label, "spec": str(spec.relative_to(ROOT)), "bed_density": rho,
                     "v_c": r.v_c, "v_c_measured": r.v_c_measured, "t_c": r.t_c, "d": r.d, "a_peak": r.a_peak,
                     "n_grains": r.n_grains, "flags": r.flags, **(extra[k] if extra else {})})


def packing_table(rows: list) -> list[str] | None:
    frames = {label: load(spec) for label, spec in VARIANTS}
    if any(df is None for df in frames.values()):
        return None
    speeds = sorted(set.intersection(*(set(df.v_c) for df in frames.values())))
    head = " | ".join(f"{v:g}" for v in speeds)
    out = ["### Packing and contact stiffness", "", "t_c (ms) at v_c (m/s):", "",
           f"| variant | bed (kg/m^3) | {head} | lowest / plateau | plateau spread | claim |",
           "|---|---|" + "---|" * len(speeds) + "---|---|---|"]
    dlines = []
    for label, spec in VARIANTS:
        df = frames[label]
        df = df[df.v_c.isin(speeds)]  # the speeds every variant ran, so that the claims compare
        c = disk_claim(df)
        rho = bed_density(spec, df)
        add_rows(rows, "packing", label, spec, df, rho)
        tcs = " | ".join(f"{1000 * t:.1f}" for t in df.t_c)
        out.append(f"| {label} | {rho:.0f} | {tcs} | {100 * c['ratio']:.0f} % | {100 * c['spread']:.0f} % | {c['verdict']} |")
        dlines.append(f"| {label} | " + " | ".join(f"{1000 * x:.1f}" for x in df.d) + " |")
    out += ["", "d (mm) at the same v_c (negative: the face stopped above the mean free surface, on the proud grains):",
            "", f"| variant | {head} |", "|---|" + "---|" * len(speeds)] + dlines
    return out


def grains_table(rows: list) -> list[str] | None:
    pts = []
    out = ["", "### Grain size (0.15, 0.3, 0.6 m/s)", "",
           "| R/d | grains across the face | grains | t_c (ms) at 0.15, 0.3, 0.6 m/s | floor: median (ms) |", "|---|---|---|---|---|"]
    for r_over_d, spec in GRAINS:
        df = load(spec)
        if df is None:
            return None
        floor = float(np.median(df.t_c))
        pts.append((2 * r_over_d, floor))
        add_rows(rows, "grains", f"R/d = {r_over_d:g}", spec, df, bed_density(spec, df))
        tcs = ", ".join(f"{1000 * t:.1f}" for t in df.t_c)
        out.append(f"| {r_over_d:g} | {2 * r_over_d:g} | {int(df.n_grains.iloc[0]):,} | {tcs} | {1000 * floor:.1f} |")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    k, c0 = np.polyfit(x, y, 1)
    at_paper = math.exp(c0 + k * math.log(PAPER_ACROSS))
    out += ["", f"Power law through the floors: t_floor ~ (grains across)^{k:.2f}; at the paper's {PAPER_ACROSS:.0f} "
            f"across it gives {1000 * at_paper:.1f} ms (an extrapolation over {PAPER_ACROSS / pts[-1][0]:.1f}x in size "
            "from three points, each one bed and one seed)."]
    return out


def strength_table(rows: list) -> list[str] | None:
    out = ["", "### Bed strength (0.15, 0.3, 0.6 m/s; the same draft scene, beds poured with each material's friction)", "",
           "| grains' contacts | bed (kg/m^3) | t_c (ms) | t50 (ms) | support from t50 to arrest (F / m g) |",
           "|---|---|---|---|---|"]
    for label, spec in STRENGTH:
        df = load(spec)
        if df is None:
            return None
        rho = bed_density(spec, df)
        ph = [phases(spec, r.run, r.m, r.g_eff) for r in df.itertuples()]
        add_rows(rows, "strength", label, spec, df, rho, extra=ph)
        out.append(f"| {label} | {rho:.0f} | " + ", ".join(f"{1000 * t:.1f}" for t in df.t_c) + " | "
                   + ", ".join(f"{1000 * p['t50']:.1f}" for p in ph) + " | "
                   + ", ".join(f"{p['support']:.2f}" for p in ph) + " |")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="run the campaigns first (campaign run -j 2)")
    args = ap.parse_args()
    if args.run:
        run_all()
    rows: list = []
    out = packing_table(rows)
    more = grains_table(rows)
    strength = strength_table(rows)
    if out is None or more is None or strength is None:
        return 1
    benchlib.write_csv(benchlib.RESULTS / "disk_floor.csv", rows)
    text = "\n".join(out + more + strength) + "\n"
    benchlib.write_md(benchlib.RESULTS / "disk_floor.md", "The disk's low-speed floor", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
