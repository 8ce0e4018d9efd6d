#!/usr/bin/env python3
"""Leads to check, not calibrations: contact sets from the literature, measured on the calibration's own bulk
tests and on Fig. 2's sphere, beside the calibrated beads.

    .venv/bin/python bench/leads.py [--run [--leads NAMES]] [--jobs 2] [--runs DIR] [--cal-runs DIR]

A lead is a contact set someone else's DEM of glass beads is reported to use.  Nothing here is fitted:
each lead's bulk behaviour (repose, poured bed density, critical-state friction, bounce: the tests and
settings of campaigns/calibration/glass-beads-bulk.toml, on fresh seeds 11 and 12) and its impacts (its
campaign in campaigns/leads/, Fig. 2's sphere at draft, seed 2) are set beside the calibrated beads'
(their record's fresh seeds; their Fig. 2 campaign of the scorecard, the same level and seed).  It asks
which of the paper's numbers a contact set can reach, and at what price in the others.

Writes bench/results/leads.{csv,md}.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import benchlib

import campaign
from campaign.api import impact_dirs_of
from campaign.model import catalog
from campaign.model.spec import load_spec
from campaign.run.calibrate import evaluate, load_calibration_spec, read_outputs
from campaign.rundir.store import read_json
from campaign.science.scorecard import paper_specs

CAL_SPEC = benchlib.ROOT / "campaigns" / "calibration" / "glass-beads-bulk.toml"
SEEDS = (11, 12)
# the calibrated beads' own contacts (campaign/model/calibrated/glass-beads-bulk.json's best point)
CALIBRATED = {"friction": 0.7928974943165966, "rolling_friction": 0.1316796455346335,
              "restitution": 0.8799255525870797, "pour_friction": 0.21952312143837951}
# name -> (contacts, its impact campaign, source, the calibration spec whose tests (and rolling model) it runs)
LEADS = {
    "goldman-dem": ({"friction": 0.1, "rolling_friction": 0.0, "restitution": 0.92},
                    "campaigns/leads/fig2-goldman-dem-contacts.toml",
                    "the Goldman group's DEM of glass beads (Maladen et al. 2011; Ding et al. 2012), as issue 15 "
                    "recalls it, not checked against the papers: friction 0.1, restitution 0.92, no rolling friction",
                    CAL_SPEC),
    "epsd2-calibrated-point": (CALIBRATED, "campaigns/leads/fig2-epsd2-calibrated-point.toml",
                               "the calibrated beads' contacts with LIGGGHTS' epsd2 rolling model instead of cdt: "
                               "does the model alone move the repose and the depth apart?",
                               benchlib.ROOT / "campaigns" / "calibration" / "glass-beads-epsd2.toml"),
    "calibrated-plain-pour": ({**CALIBRATED, "pour_friction": CALIBRATED["friction"]},
                              "campaigns/leads/fig2-calibrated-plain-pour.toml",
                              "the calibrated beads' contacts poured at their own friction (0.793) instead of 0.220: the "
                              "same contacts and critical state, a looser bed; does the depth follow phi - phi_cs?",
                              CAL_SPEC),
}


def lead_point(spec, contacts: dict) -> list[float]:
    """The point in [0, 1]^n of the calibration's free parameters that is this contact set, poured plainly
    (pour friction = its own friction) unless it names its pour friction."""
    want = {"pour_friction": contacts["friction"], **contacts}
    return [(want[k] - lo) / (hi - lo) for k, lo, hi in spec.free]


def bulk_rows(cal_root: Path, jobs: int, run: set[str]) -> list[dict]:
    rows = []
    for name, (contacts, _, source, cal_spec) in LEADS.items():
        spec = load_calibration_spec(cal_spec)
        if name not in run:  # reading never runs a test: the committed rows of the lead's bulk tests stand
            rows += [r for t in spec.targets for r in _committed(name, "bulk", t.name)]
            continue
        got = evaluate(spec, [lead_point(spec, contacts)], list(SEEDS), cal_root, jobs)[0]
        for t in spec.targets:
            v = got["targets"].get(t.name, {})
            rows.append({"set": name, "kind": "bulk", "quantity": t.name, "value": v.get("mean"), "sd": v.get("sd"),
                         "n": v.get("n"), "target": t.value, "tolerance": t.tolerance, "source": source})
    cal = catalog.MATERIALS["glass-beads-bulk"].calibration
    for t in cal["targets"]:
        v = cal["validation"]["targets"].get(t["name"], {})
        rows.append({"set": "glass-beads-bulk", "kind": "bulk", "quantity": t["name"], "value": v.get("mean"),
                     "sd": v.get("sd"), "n": v.get("n"), "target": t["value"], "tolerance": t["tolerance"],
                     "source": "the calibrated beads (campaign/model/calibrated/glass-beads-bulk.json, fresh seeds)"})
    return rows + critical_packing_rows(cal_root)


PHI_CS = "phi_cs (the shear cell's critical packing)"
PHI_BED = "phi of the impact beds"


def critical_packing_rows(cal_root: Path) -> list[dict]:
    """The shear cell's critical-state packing phi_cs of each set, read from the runs of its bulk tests (the same
    runs as its critical_friction row; nothing run): how dense a bed is against its own critical state is what
    Umbanhowar & Goldman (PRE 82, 010301, 2010) found impact to depend on."""
    cal = catalog.MATERIALS["glass-beads-bulk"].calibration
    points = [(name, load_calibration_spec(cs), None, list(SEEDS), contacts)
              for name, (contacts, _, _, cs) in LEADS.items()]
    points.append(("glass-beads-bulk", load_calibration_spec(CAL_SPEC), cal["validation"]["x"],
                   list(cal["validation_seeds"]), None))
    rows = []
    for name, spec, x, seeds, contacts in points:
        got = read_outputs(spec, x if x is not None else lead_point(spec, contacts), seeds, cal_root,
                           "critical_friction", "phi_cs")
        if got:
            rows.append({"set": name, "kind": "bulk", "quantity": PHI_CS, "value": float(np.mean(got)),
                         "sd": float(np.std(got, ddof=1)) if len(got) > 1 else None, "n": len(got),
                         "source": "the shear runs of the set's critical_friction row"})
        else:  # its runs are not on this machine: the committed row stands
            rows += _committed(name, "bulk", PHI_CS)
    return rows


def _committed(name: str, kind: str, quantity: str) -> list[dict]:
    """The committed row of one set's quantity (bench/results/leads.csv), for what is not measured again here."""
    committed = benchlib.RESULTS / "leads.csv"
    if not committed.exists():
        return []
    old = pd.read_csv(committed)
    old = old[(old["set"] == name) & (old["kind"] == kind) & (old["quantity"] == quantity)].drop_duplicates("quantity")
    cols = ["set", "kind", "quantity", "value", "sd", "n", "target", "tolerance", "source"]
    return old[[c for c in cols if c in old.columns]].dropna(axis=1, how="all").to_dict("records")


def relative_packing_rows(df: pd.DataFrame) -> list[dict]:
    """phi of the impact beds minus phi_cs, per set that has both: how far above its critical state a bed is."""
    rows = []
    for name, g in df.groupby("set", sort=False):
        bed, cs = g[g["quantity"] == PHI_BED], g[g["quantity"] == PHI_CS]
        if len(bed) and len(cs):
            rows.append({"set": name, "kind": "fig2", "quantity": "phi of the impact beds - phi_cs",
                         "value": float(bed["value"].iloc[0] - cs["value"].iloc[0])})
    return rows


def bed_packing(spec, root: Path) -> list[float]:
    """The packing fraction of each distinct bed the spec's done impacts ran in (bed.json's phi_bulk)."""
    beds = {}
    for d in impact_dirs_of(spec, root):
        bed = (read_json(d / "params.json") or {}).get("params", {}).get("bed_dir")
        got = read_json(d.parent / bed / "bed.json") if bed else None
        if got and got.get("phi_bulk") is not None:
            beds[bed] = float(got["phi_bulk"])
    return list(beds.values())


def fig2_fit(df: pd.DataFrame) -> dict:
    """d against v_c over the unflagged runs: slope and intercept with their standard errors."""
    ok = df[df["flags"].fillna("") == ""] if "flags" in df.columns else df
    if len(ok) < 2:
        return {}
    x, y = ok["v_c"].to_numpy(float), ok["d"].to_numpy(float)
    (slope, icept), cov = np.polyfit(x, y, 1, cov=True) if len(ok) > 2 else (np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return {"slope": slope, "slope_se": float(np.sqrt(cov[0, 0])), "intercept": icept,
            "intercept_se": float(np.sqrt(cov[1, 1])), "speeds": ",".join(f"{v:g}" for v in sorted(x))}


def impact_rows(root: Path, jobs: int, run: set[str]) -> list[dict]:
    rows = []
    sets = [(name, load_spec(benchlib.ROOT / lead[1])) for name, lead in LEADS.items()]
    cal = paper_specs("draft", material=catalog.MATERIALS["glass-beads-bulk"], only=("fig2-bronze-depth",))[0]
    for name, spec in sets:
        if name in run:
            campaign.Campaign(spec, root).run(jobs=jobs)
    for name, spec in [*sets, ("glass-beads-bulk", cal)]:
        df = campaign.results(spec, root)
        if df.empty:
            continue
        # the speeds of each lead's own campaign; the calibrated beads' at every speed a lead has
        speeds = sorted(spec.v_c) if name in LEADS else sorted({v for _, s in sets for v in s.v_c})
        fit = fig2_fit(df[df["v_c"].isin(speeds)])
        for _, r in df[df["v_c"].isin(speeds)].iterrows():
            rows.append({"set": name, "kind": "fig2", "quantity": f"d at {r['v_c']:g} m/s", "value": r["d"],
                         "flags": r["flags"] if isinstance(r["flags"], str) else "", "campaign": spec.name})
        phi = bed_packing(spec, root)
        if phi:
            rows.append({"set": name, "kind": "fig2", "quantity": PHI_BED, "value": float(np.mean(phi)),
                         "sd": float(np.std(phi, ddof=1)) if len(phi) > 1 else None, "n": len(phi),
                         "campaign": spec.name})
        if fit:
            rows.append({"set": name, "kind": "fig2", "quantity": f"slope over {fit['speeds']} m/s", "value": fit["slope"],
                         "sd": fit["slope_se"], "target": 0.0189, "campaign": spec.name})
            rows.append({"set": name, "kind": "fig2", "quantity": f"intercept over {fit['speeds']} m/s",
                         "value": fit["intercept"], "sd": fit["intercept_se"], "target": 0.0185, "campaign": spec.name})
    return rows


def report(df: pd.DataFrame) -> str:
    lines = [benchlib.header("Leads to check: literature contact sets on the bulk tests and Fig. 2"), ""]
    for name, (contacts, path, source, cal_spec) in LEADS.items():
        lines.append(f"- **{name}**: {source}; its bulk tests those of `{cal_spec.relative_to(benchlib.ROOT)}`, its "
                     f"impacts `{path}`.")
    lines += ["- **glass-beads-bulk**: the calibrated beads (friction 0.793, rolling 0.132, restitution 0.880, pour "
              "friction 0.220), their Fig. 2 campaign of the scorecard (draft, seed 2).", "",
              "Bulk: mean (sd) over fresh seeds; Fig. 2: draft, seed 2, d of each run (flagged runs marked and left out "
              "of the line), the slope and intercept of d = slope v_c + intercept over the same speeds "
              "(+/- the fit's standard error).", ""]
    sets = list(dict.fromkeys(df["set"]))
    lines += ["| quantity | target or paper | " + " | ".join(sets) + " |", "|---|---|" + "---|" * len(sets)]
    for (kind, q), g in df.groupby(["kind", "quantity"], sort=False):
        tgt = g["target"].dropna()
        tcell = (f"{tgt.iloc[0]:g}" + (f" +/- {g['tolerance'].dropna().iloc[0]:g}" if "tolerance" in g and
                                       g["tolerance"].notna().any() else "")) if len(tgt) else "-"
        cells = []
        for s in sets:
            r = g[g["set"] == s]
            if r.empty or pd.isna(r["value"].iloc[0]):
                cells.append("-")
                continue
            r = r.iloc[0]
            v = r["value"] * (100 if q.startswith(("d at", "intercept")) else 1)
            sd = r.get("sd")
            sd = sd * (100 if q.startswith("intercept") else 1) if sd is not None and pd.notna(sd) else None
            unit = " cm" if q.startswith(("d at", "intercept")) else ""
            flag = f" ({r['flags']})" if isinstance(r.get("flags"), str) and r.get("flags") else ""
            cells.append(f"{v:.4g}{unit}" + (f" ({sd:.2g})" if sd is not None else "") + flag)
        lines.append(f"| {kind}: {q} | {tcell} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="store_true", help="run what is missing (bulk tests and impacts), then report; "
                    "without it the bulk rows are the committed ones")
    ap.add_argument("--leads", default=",".join(LEADS), help="with --run: only these leads (comma-separated: "
                    + ", ".join(LEADS) + "); the others' committed bulk rows stand")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=None, help="runs folder of the impacts (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--cal-runs", default=None, help="runs folder of the bulk tests (default: the same)")
    args = ap.parse_args()
    root = benchlib.runs_root(args.runs)
    cal_root = Path(args.cal_runs).resolve() if args.cal_runs else root
    run = {n for n in args.leads.split(",") if n} if args.run else set()
    unknown = run - set(LEADS)
    if unknown:
        ap.error(f"--leads {','.join(sorted(unknown))}: allowed: {', '.join(LEADS)}")
    df = pd.DataFrame(bulk_rows(cal_root, args.jobs, run) + impact_rows(root, args.jobs, run))
    df = pd.concat([df, pd.DataFrame(relative_packing_rows(df))], ignore_index=True)
    return benchlib.write_results("leads", df, report)


if __name__ == "__main__":
    sys.exit(main())
