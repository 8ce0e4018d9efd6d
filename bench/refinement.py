#!/usr/bin/env python3
"""Reduced scenes validated: a symmetric sector and a locally refined bed against the homogeneous full scene.

    .venv/bin/python bench/refinement.py [--run [--study NAME ...] [--variants NAME,...|none] [--seeds 2,3] [--bulk]]
                                         [--jobs 2] [--runs DIR]
    .venv/bin/python bench/refinement.py --write-spec STUDY/VARIANT

A study is one campaign (its level, material, impactor and speeds) run as several variants that differ only in the
scene's reduction ([scene] sector, refine_*), each on the same replicate seeds.  Its reference is the homogeneous
full scene of the same level.  Per variant and speed: the mean and standard deviation over seeds of d, t_c, a_peak
and a_stop; per reduced variant and speed: its difference from the reference, the standard error of that difference
from both variants' seed scatter, and whether it lies within two of them (a difference smaller than the scatter is
no difference; a larger one is the reduction's error, which the convergence budget carries).  Cost: the core-seconds
LIGGGHTS spent in its loops (beds and impacts), measured (where the runner's CPU line gives less, that CPU: a
loaded machine stretches the loops' wall time, not their work), and the grains, against the reference's.  The bed's
layering at the planes (solid fraction within a mean diameter of the plane over the bulk's) and a refined bed's
zone census (the share of each zone's grains that settled outside it) come from bed.json.

Without --run it reports from the runs on disk and the committed rows (a row carries its case key and cost; a
committed row stands for its case while the case is planned unchanged, so a later session on a new machine keeps
what an earlier one measured, and --run runs only what no row holds).  Writes bench/results/refinement.{csv,md},
refinement_costs.csv (each variant's cost) and refinement_diffs.csv (each comparison by speed and quantity).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

import benchlib

import campaign
from campaign.errors import SetupError
from campaign.kinds import bulk_kinds, identify
from campaign.kinds.bed import measure
from campaign.machine import Machine
from campaign.model import catalog
from campaign.model.contacts import simulated_material
from campaign.model.scene import FIDELITY
from campaign.model.spec import parse_spec, spec_toml
from campaign.outputs.post import read_history, smooth
from campaign.plan import make_plan
from campaign.run.calibrate import run_tests
from campaign.rundir.identity import Namer, canonical_json, params_dict
from campaign.rundir.store import read_json

QUANTITIES = ("d", "t_c", "a_peak", "a_stop")
WITHIN = 2.0  # a difference within this many standard errors is no difference


@dataclass(frozen=True)
class Study:
    name: str
    spec: str  # the campaign, relative to the checkout: its level, material, impactor, speeds
    seeds: tuple[int, ...]
    variants: dict  # name -> [scene] overrides ({}: homogeneous and full)
    reference: str
    note: str
    level: str = ""  # the study's level where it is not its campaign's
    speeds: tuple = ()  # the study's speeds where they are not its campaign's
    scene: tuple = ()  # ((key, value), ...): [scene] every variant shares (its own overrides on top)
    also: tuple = ()  # further references each reduced variant is compared with


STANDARD = {"level": "standard", "speeds": (1.0, 3.0, 5.0)}
QUARTER = {"sector": 90}
NARROW = {"sector": 90, "refine_steps": 1, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75}
STUDIES = {
    "sector-draft": Study(
        "sector-draft", "campaigns/paper/fig2-bronze-depth.toml", (2, 3, 4),
        {"full": {}, "quarter": QUARTER, "half": {"sector": 180}}, "full",
        "Fig. 2's campaign (draft, R/d 4.5, glass-beads, bronze R = 1.91 cm at 0.5-5 m/s): the whole bed against a "
        "90 and a 180 degree sector between frictionless planes"),
    "refine-standard": Study(
        "refine-standard", "campaigns/paper/fig2-bronze-depth.toml", (2, 3, 4),
        {"quarter": QUARTER, "quarter-refined": {**QUARTER, "refine_steps": 1}, "quarter-refined-narrow": NARROW,
         "full": {}},
        "quarter",
        "Fig. 2's sphere at the standard level's domain (R/d 4.5, wall 4.5 R, bottom 3 R), in a quarter sector: "
        "homogeneous against a refined bed (the level's grains in a cup around the path, 2x coarser grains beyond; "
        "the cup 2.5 R wide reaching 1.5 R below the predicted depth, or 1.75 R and 0.75 R: narrow); and each "
        "against the homogeneous full scene (`full`), the two reductions' error together", also=("full",),
        **STANDARD),
    "reduced-rd6": Study(
        "reduced-rd6", "campaigns/paper/fig2-bronze-depth.toml", (2, 3, 4),
        {"full": {}, "quarter": QUARTER, "quarter-refined-narrow": NARROW,
         "quarter-refined-narrow-2": {**NARROW, "refine_steps": 2},
         "quarter-refined-narrow-2-in-place": {**NARROW, "refine_steps": 2, "settle_in_place": 1}}, "full",
        "Fig. 2's sphere at the standard level's domain with grains at R/d 6: the homogeneous full scene against a "
        "quarter sector and the quarter refined as the grain-size axis runs it (narrow cup); the refined quarter "
        "against the homogeneous quarter (`quarter`), the refinement's error alone at R/d 6; and a second coarser "
        "zone (4x the level's grains beyond a 2x shell: `-2`) against the one-step refinement "
        "(`quarter-refined-narrow`), the price of the cheaper bed R/d 12 would run (its 1 m/s bed, sized for the "
        "shallower crater, has no room for the 4x zone: it is the one-step bed, the same runs: not compared); its "
        "beds settled by their grains were held by fine grains strayed onto the "
        "coarse surface (seed 2's never settled), and settled in place (`-in-place`) by the same strays in the outer "
        "zone (not done: stopped past 150k steps at 6-22x its threshold), so the grain-size axis does not grade "
        "further (docs/scene-model.md)",
        scene=(("r_over_d", 6.0),), also=("quarter", "quarter-refined-narrow"), **STANDARD),
}


# The bulk tests of a refined bed's grains: the coarse zone's grains (refine_ratio x the level's) against the level's
# own, each test at both sizes on the same seeds, the material at the level's DEM modulus (as its beds run).
BULK_LEVEL = "draft"
BULK_SEEDS = (1, 2, 3)
BULK_SIZES = (4.0e-3, 8.0e-3)  # m: the bulk tests' own mean diameter (the draft beds' size) and twice it
BULK_TESTS = {"pile": ("angle_deg", "bulk_density"), "packing": ("phi_poured",), "shear": ("mu_cs", "phi_cs")}


def bulk_params() -> list[tuple[str, float, int, object]]:
    """(test, mean diameter, seed, its parameters) of every bulk test of the comparison."""
    mat = simulated_material(catalog.MATERIALS["glass-beads"], FIDELITY[BULK_LEVEL], None, None)
    kinds = bulk_kinds()
    return [(test, d, seed, kinds[test].bulk.build(mat, seed, **({"d_mean": d})))
            for test in BULK_TESTS for d in BULK_SIZES for seed in BULK_SEEDS]


def bulk_key(params) -> str:
    """A bulk test's case key: a short digest of its parameters, whatever the LIGGGHTS version that runs it."""
    return hashlib.sha256(canonical_json(params_dict(params)).encode()).hexdigest()[:16]


BULK_COORDS = ["study", "test", "d_mean", "seed"]


def bulk_keys() -> dict[tuple, str]:
    """(study, test, d_mean, seed) -> case key of every bulk test of the comparison."""
    return {("bulk", test, str(d), seed): bulk_key(params) for test, d, seed, params in bulk_params()}


def run_bulk(root: Path, jobs: int, execute: bool) -> pd.DataFrame:
    """Run (with ``execute``) what is not done, then read the bulk tests done on disk (reading writes nothing);
    one row a test, size and seed."""
    tests = bulk_params()
    cdir = root / "refinement-bulk"
    if execute:  # what neither this disk nor the committed rows hold
        done = run_bulk(root, jobs, execute=False)
        kept = benchlib.keep_committed(done, benchlib.RESULTS / "refinement.csv", bulk_keys(), BULK_COORDS)
        have = {(t, str(d), int(s)) for t, d, s in zip(kept.get("test", ()), kept.get("d_mean", ()), kept.get("seed", ()))}
        run_tests([(f"{test} d{d * 1e3:g}mm s{seed}", params) for test, d, seed, params in tests
                   if (test, str(d), seed) not in have], cdir, jobs, print)
    try:
        version = Machine.from_env().version()
    except SetupError:
        return pd.DataFrame()
    kinds = bulk_kinds()
    out = []
    for test, d, seed, params in tests:
        res = read_json(cdir / identify(params, version)[1] / kinds[test].bulk.result_file)
        if res is None:
            continue
        out.append({"study": "bulk", "test": test, "d_mean": d, "seed": seed, "case_key": bulk_key(params),
                    **{f: float(res[f]) for f in BULK_TESTS[test]}})
    return pd.DataFrame(out)


def bulk_md(df: pd.DataFrame) -> str:
    if df.empty:
        return ""
    lines = ["\n## bulk: the coarse zone's grains against the level's\n",
             "The calibration's bulk tests (pile: angle of repose and bulk density; packing: the poured solid fraction; "
             f"shear: the critical-state friction and packing) of glass-beads at the {BULK_LEVEL} level's DEM modulus, "
             f"its grains scaled to a mean diameter of {BULK_SIZES[0] * 1e3:g} mm (the draft beds') and "
             f"{BULK_SIZES[1] * 1e3:g} mm (a refined bed's coarse zone), each test's geometry in grain diameters; "
             f"seeds {', '.join(map(str, BULK_SEEDS))}. Mean +/- standard deviation; the difference with the standard "
             f"error of the difference (**bold** beyond {WITHIN:g} of them).\n",
             "| test | quantity | " + " | ".join(f"{d * 1e3:g} mm" for d in BULK_SIZES) + " | difference |",
             "|---|---|---|---|---|"]
    for test, fields in BULK_TESTS.items():
        for f in fields:
            if f not in df.columns:
                continue
            g = [df[(df.test == test) & np.isclose(df.d_mean, d)][f].dropna() for d in BULK_SIZES]
            if any(len(x) == 0 for x in g):
                continue
            cells = [f"{x.mean():.4g} +/- {x.std(ddof=1):.2g} (n={len(x)})" if len(x) > 1 else f"{x.mean():.4g}" for x in g]
            diff = g[1].mean() - g[0].mean()
            # a standard error of the difference only where both sizes have seeds to scatter
            se = math.sqrt(sum(x.var(ddof=1) / len(x) for x in g)) if all(len(x) > 1 for x in g) else 0.0
            txt = f"{diff:+.3g} +/- {se:.2g}" if se > 0 else f"{diff:+.3g}"
            lines.append(f"| {test} | {f} | " + " | ".join(cells) + f" | {txt if se == 0 or abs(diff) <= WITHIN * se else f'**{txt}**'} |")
    return "\n".join(lines) + "\n"


def variant_spec(study: Study, variant: str) -> dict:
    """The spec (a dict) of one variant: the study's campaign with the variant's [scene] and the study's seeds."""
    data = tomllib.loads((benchlib.ROOT / study.spec).read_text())
    data["name"] = f"refinement-{study.name}-{variant}"
    data["fidelity"] = study.level or data["fidelity"]
    data["bed"] = {k: v for k, v in data["bed"].items() if k != "seed"}
    data["sweep"] = {**data["sweep"], "seed": list(study.seeds)}
    if study.speeds:
        data["sweep"]["v_c"] = list(study.speeds)
    scene = {**data.get("scene", {}), **dict(study.scene)}
    scene.update(study.variants[variant])
    if scene:
        data["scene"] = scene
    else:
        data.pop("scene", None)
    data.pop("description", None)
    return data


def cluster_spec_path(study: str, variant: str) -> Path:
    """Where a variant's cluster spec is written: bench/specs/refinement-<study>-<variant>.toml."""
    return benchlib.ROOT / "bench" / "specs" / f"refinement-{study}-{variant}.toml"


def write_cluster_spec(study: Study, variant: str) -> Path:
    """bench/specs/refinement-<study>-<variant>.toml: a variant beyond this machine (its spec as the study plans it,
    so its runs are the study's: same parameters, same case keys), with its plan's size."""
    data = variant_spec(study, variant)
    core_h, grains = benchlib.plan_core_hours(parse_spec(data, source="bench/refinement.py"))
    path = cluster_spec_path(study.name, variant)
    header = (f"The `{variant}` variant of bench/refinement.py's study {study.name}, beyond this machine: written by\n"
              f"`.venv/bin/python bench/refinement.py --write-spec {study.name}/{variant}`.  Beds of up to {grains:,}\n"
              f"grains; `campaign plan` estimates {core_h:.1f} core-hours at this machine's throughput.  For a cluster:\n"
              f"  campaign plan bench/specs/{path.name}\n"
              + benchlib.submit_lines(parse_spec(data, source="bench/refinement.py"), path.name) +
              f"then copy the run folders into the study's runs (<runs>/{data['name']}/) and\n"
              "`bench/refinement.py` reads them with the rest.")
    path.write_text(spec_toml(data, header))
    return path


def run_rows(study: Study, variant: str, root: Path) -> tuple[list[dict], dict[tuple, str]]:
    """(one row an impact of the variant done on disk, with its own cost and its bed's; the case key of every
    impact the variant plans, by (study, variant, v_c, seed)).  The cost columns travel with the row, so a report
    grown across sessions prices the rows whose run folders are gone as it prices those on disk."""
    spec = parse_spec(variant_spec(study, variant), source=f"{study.name}/{variant}")
    planned = {(study.name, variant, v, seed): key for (v, seed), key in benchlib.planned_case_keys(spec).items()}
    try:
        version = Machine.from_env().version()
    except SetupError:  # no LIGGGHTS here: nothing on disk can be read as done, the committed rows stand
        return [], planned
    df = campaign.results(spec, runs=root)
    name_of = Namer(version)
    plan = make_plan(spec, version)
    cdir = root / spec.name
    beds = {}
    for b in plan.beds:
        rd = cdir / name_of(b.params)
        if not (rd / "bed.json").exists():
            continue
        meta = json.loads((rd / "bed.json").read_text())
        layering = meta.get("plane_layering") or bed_layering(rd, b.params)  # a bed reduced before it was measured
        zones = [z["misplaced"] for z in meta.get("zones", [])]
        bed = {"bed": rd.name, "bed_core_s": benchlib.cost_of(rd).get("core_seconds") or math.nan,
               "bed_grains": int(meta["n_grains"]),
               "bed_layering": math.nan if layering.get("ratio") is None else float(layering["ratio"]),
               "bed_misplaced": max(zones) if zones else math.nan}
        for k in b.impacts:
            beds[k] = bed
    out = []
    by_case = {(round(float(r["v_c"]), 6), int(r["seed"])): r for _, r in df.iterrows()}
    for k, i in enumerate(plan.impacts):
        rd = cdir / name_of(i.params)
        r = by_case.get((round(float(i.case.v_c), 6), int(i.case.seed)))
        if r is None or k not in beds or not (rd / "result.json").exists():
            continue
        out.append({"study": study.name, "variant": variant, "v_c": float(r["v_c"]), "seed": int(r["seed"]),
                    "n_grains": int(r["n_grains"]), "flags": r["flags"] or "",
                    **{q: float(r[q]) for q in QUANTITIES},
                    "case_key": planned[(study.name, variant, round(float(i.case.v_c), 6), int(i.case.seed))],
                    "core_s": benchlib.cost_of(rd).get("core_seconds") or math.nan,
                    "noise": force_noise(rd / "history.txt"), **beds[k]})
    return out, planned


COORDS = ["study", "variant", "v_c", "seed"]


def seeds_to_run(study: Study, variant: str, root: Path) -> list[int]:
    """The study's seeds of which the variant has a planned impact neither done on disk nor standing in the committed
    rows (a seed measured in an earlier session on another machine is not run again)."""
    # the cases done on disk, read as results (not run_rows: its costs and force noise read every history)
    spec = parse_spec(variant_spec(study, variant), source=f"{study.name}/{variant}")
    planned = {(study.name, variant, v, seed): key for (v, seed), key in benchlib.planned_case_keys(spec).items()}
    done = campaign.results(spec, runs=root)
    fresh = pd.DataFrame({"study": study.name, "variant": variant, "v_c": done["v_c"], "seed": done["seed"]}) \
        if len(done) else pd.DataFrame()
    kept = benchlib.keep_committed(fresh, benchlib.RESULTS / "refinement.csv", planned, COORDS)
    done = {(round(float(v), 6), int(s)) for v, s in zip(kept.get("v_c", ()), kept.get("seed", ()))}
    return [seed for seed in study.seeds if any((v, s) not in done for (_, _, v, s) in planned if s == seed)]


COST_COLUMNS = ("core_s", "noise", "bed", "bed_core_s", "bed_grains", "bed_layering", "bed_misplaced")


def variant_cost(rows: pd.DataFrame, planned: dict[tuple, str], study: str, variant: str) -> dict:
    """A variant's cost from its rows: the core-seconds a seed (its impacts' and their beds', each bed once), the
    mean over the seeds whose every planned impact has a row with its cost (NaN if none: a partial sum is no
    cost), the grains a seed, the planes' layering (mean over beds), the zones' worst misplaced share and the
    median force noise."""
    sub = rows[(rows["study"] == study) & (rows["variant"] == variant)] if len(rows) else rows
    for c in COST_COLUMNS:
        if c not in sub.columns:
            sub = sub.assign(**{c: math.nan})
    want = {}
    for (s, v, _, seed) in planned:
        if (s, v) == (study, variant):
            want[seed] = want.get(seed, 0) + 1
    per_seed, grains, costed = [], [], []
    for seed, n in want.items():
        g = sub[sub["seed"] == seed]
        beds = g.drop_duplicates("bed") if len(g) else g
        if len(g) == n and np.isfinite(g["core_s"].astype(float)).all() and np.isfinite(
                beds["bed_core_s"].astype(float)).all():
            per_seed.append(float(g["core_s"].sum() + beds["bed_core_s"].sum()))
            grains.append(float(beds["bed_grains"].sum()))
            costed.append(seed)
    beds = sub.dropna(subset=["bed"]).drop_duplicates("bed")
    lay = beds["bed_layering"].dropna()
    mis = beds["bed_misplaced"].dropna()
    noise = sub["noise"].dropna()
    return {"core_s_per_seed": float(np.mean(per_seed)) if per_seed else math.nan,
            "grains_per_seed": float(np.mean(grains)) if grains else math.nan,
            "seeds_costed": len(costed), "layering": float(lay.mean()) if len(lay) else math.nan,
            "misplaced": float(mis.max()) if len(mis) else math.nan,
            "noise": float(noise.median()) if len(noise) else math.nan}


COSTS_CSV = "refinement_costs.csv"


def rows_provenance(rows: pd.DataFrame, study: str, variant: str) -> dict:
    """The commit, host and date most of a variant's rows were collected at (what its price was measured at; empty
    if it has none), not the report's own."""
    sub = rows[(rows["study"] == study) & (rows["variant"] == variant)] if len(rows) else rows
    commits = sub["commit"].dropna() if len(sub) and "commit" in sub.columns else ()
    if not len(commits):
        return {"commit": "", "host": "", "date": ""}
    commit = commits.mode().iloc[0]
    first = sub[sub["commit"] == commit].iloc[0]
    return {k: first[k] for k in ("commit", "host", "date")}


def costs_of(rows: pd.DataFrame, planned: dict[tuple, str]) -> pd.DataFrame:
    """Every variant's cost (``variant_cost``) from its rows; a variant none of whose seeds can be priced from its
    rows (their runs gone before rows carried their cost) keeps the committed aggregate of bench/results/
    refinement_costs.csv, which says its commit and date."""
    fresh = []
    for name, study in STUDIES.items():
        for variant in study.variants:
            fresh.append({"study": name, "variant": variant, **variant_cost(rows, planned, name, variant),
                          **rows_provenance(rows, name, variant)})
    fresh = pd.DataFrame(fresh)
    path = benchlib.RESULTS / COSTS_CSV
    if not path.exists():
        return fresh
    old = pd.read_csv(path).set_index(["study", "variant"])
    out = []
    for _, r in fresh.iterrows():
        k = (r["study"], r["variant"])
        has_rows = len(rows) and ((rows["study"] == k[0]) & (rows["variant"] == k[1])).any()
        # a variant with rows (of cases planned as now) but none priced keeps its committed aggregate; one without
        # rows keeps nothing (its cases changed: its old price is another case's)
        if k in old.index and has_rows and not r["seeds_costed"] and old.loc[k, "seeds_costed"] > 0:
            kept = {**r.to_dict(), **{c: old.loc[k, c] for c in ("core_s_per_seed", "grains_per_seed", "seeds_costed",
                                                                 "commit", "host", "date")}}
            for c in ("layering", "misplaced", "noise"):  # measured on beds and impacts no longer here
                if not math.isfinite(r[c]):
                    kept[c] = old.loc[k, c]
            out.append(kept)
        else:
            out.append(r.to_dict())
    return pd.DataFrame(out)


def bed_layering(rd: Path, params) -> dict:
    """The layering at the plane x = 0 of a bed whose bed.json predates it, measured on its dump (read only)."""
    return measure(rd, params)["plane_layering"]


NOISE_BANDS = (10, 50)  # history samples (1e-4 s): the force smoothed over 1 ms (a_peak's band) against 5 ms


def force_noise(history: Path) -> float:
    """The force's fluctuation in a_peak's band relative to its mean while the impactor is in contact: the standard
    deviation of F_z smoothed over 1 ms less F_z smoothed over 5 ms, over the mean of the latter.  A sector's force
    is 360 / sector times the force of a sector's contacts: its relative fluctuation sqrt(360 / sector) times the
    whole bed's if the sectors' fluctuations are independent, and the peak of a noisier signal is higher."""
    f = read_history(history)["F_z"]
    f = f[f > 0.05 * f.max()]
    fine, coarse = smooth(f, NOISE_BANDS[0]), smooth(f, NOISE_BANDS[1])
    return float(np.std(fine - coarse) / np.mean(coarse))


def same_runs(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Whether two variants' rows at a speed are the same runs: the same seeds, every quantity equal to the last
    digit (LIGGGHTS on one rank repeats a deck exactly; a variant whose change a bed has no room for runs the
    reference's deck)."""
    key = ["seed", *QUANTITIES]
    x, y = a[key].sort_values("seed").to_numpy(float), b[key].sort_values("seed").to_numpy(float)
    return x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=True))


def compare(df: pd.DataFrame, study: Study, reference: str | None = None) -> pd.DataFrame:
    """Per reduced variant and speed: the reference's and the variant's mean +/- sd over seeds, their difference
    (relative to the reference's mean), its standard error and whether it is within WITHIN of them."""
    out = []
    reference = reference or study.reference
    ref = df[df["variant"] == reference]
    for k, variant in enumerate(study.variants):
        if variant == reference:
            continue
        var = df[df["variant"] == variant]
        before = df[df["variant"].isin(list(study.variants)[:k])]
        for v in sorted(set(ref["v_c"]) & set(var["v_c"])):
            a, b = ref[ref["v_c"] == v], var[var["v_c"] == v]
            earlier = (e for _, e in before[before["v_c"] == v].groupby("variant"))
            if same_runs(a, b) or any(same_runs(e, b) for e in earlier):
                # the same beds and impacts as the reference's, or as a variant's compared before it (a scene the
                # variant leaves as it was): no comparison, or one already counted
                continue
            row = {"variant": variant, "v_c": v, "seeds_ref": len(a), "seeds": len(b)}
            for q in QUANTITIES:
                ma, mb = a[q].mean(), b[q].mean()
                sa = a[q].std(ddof=1) if len(a) > 1 else math.nan
                sb = b[q].std(ddof=1) if len(b) > 1 else math.nan
                # the difference's standard error from both variants' seeds: none while either has one seed
                se = math.sqrt(sa**2 / len(a) + sb**2 / len(b)) if len(a) > 1 and len(b) > 1 else math.nan
                diff = (mb - ma) / ma
                row.update({f"{q}_ref": ma, f"{q}_ref_sd": sa, f"{q}": mb, f"{q}_sd": sb, f"{q}_diff": diff,
                            f"{q}_se": se / abs(ma) if se > 0 else math.nan,  # NaN stays NaN
                            f"{q}_within": bool(se > 0 and abs(mb - ma) <= WITHIN * se)})  # NaN > 0 is False
            out.append(row)
    return pd.DataFrame(out)


def fmt_pct(x) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{100 * x:+.1f} %"


def fmt(x, spec: str, none: str = "—") -> str:
    return none if x is None or not math.isfinite(float(x)) else format(float(x), spec)


def differences_md(cmp: pd.DataFrame, study: Study, reference: str) -> list[str]:
    """The table of each variant's difference from ``reference`` by speed, and a line a variant."""
    if cmp.empty:
        return []
    body = [f"\nDifference from `{reference}`, relative to its mean, with the standard error of the difference from "
            f"both variants' seed scatter; **bold**: beyond {WITHIN:g} standard errors (a real difference).\n",
            "| variant | v_c (m/s) | seeds | d ref (cm) | Δd | Δt_c | Δa_peak | Δa_stop |",
            "|---|---|---|---|---|---|---|---|"]
    for _, r in cmp.iterrows():
        cells = []
        for q in QUANTITIES:
            txt = f"{fmt_pct(r[f'{q}_diff'])} ± {fmt_pct(r[f'{q}_se']).lstrip('+')}"
            cells.append(txt if r[f"{q}_within"] or not math.isfinite(r[f"{q}_se"]) else f"**{txt}**")
        body.append(f"| {r['variant']} | {r['v_c']:g} | {r['seeds_ref']}/{r['seeds']} | "
                    f"{100 * r['d_ref']:.2f}" + (f" ± {100 * r['d_ref_sd']:.2f}" if math.isfinite(r["d_ref_sd"]) else "")
                    + " | " + " | ".join(cells) + " |")
    for variant in study.variants:
        sub = cmp[cmp["variant"] == variant]
        if sub.empty:
            continue
        worst = {q: float(np.nanmax(np.abs(sub[f"{q}_diff"]))) for q in QUANTITIES}
        tested = int(np.isfinite(sub[[f"{q}_se" for q in QUANTITIES]].to_numpy(float)).sum())
        within = int(sub[[f"{q}_within" for q in QUANTITIES]].values.sum())
        # a bias small against each speed's scatter shows in the sign shared by the speeds (their beds are apart
        # by seed, shared by speeds within a seed: the speeds are not wholly independent)
        signs = {q: (float(sub[f"{q}_diff"].mean()), int((sub[f"{q}_diff"] > 0).sum()), len(sub)) for q in QUANTITIES}
        body.append(f"\n`{variant}` against `{reference}`: largest |difference| over the speeds: " +
                    ", ".join(f"{q} {100 * w:.1f} %" for q, w in worst.items()) +
                    "; mean over the speeds (speeds above the reference): " +
                    ", ".join(f"{q} {100 * m:+.1f} % ({k} of {n})" for q, (m, k, n) in signs.items()) +
                    (f"; within {WITHIN:g} standard errors at {within} of the {tested} (speed, quantity) pairs "
                     "whose variants both have several seeds." if tested else
                     "; no standard error yet (the reference or the variant has one seed)."))
    return body


def to_measure(study: Study, sdf: pd.DataFrame) -> list[str]:
    """'variant seeds [...]: N core-hours' of every variant with seeds no row measures, priced by the plan."""
    out = []
    for variant in study.variants:
        data = variant_spec(study, variant)
        have = sdf[sdf["variant"] == variant]
        n_speeds = len(data["sweep"]["v_c"])
        seeds = [s for s in study.seeds if int((have["seed"] == s).sum()) < n_speeds]
        if seeds:
            data["sweep"]["seed"] = seeds
            core_h, grains = benchlib.plan_core_hours(parse_spec(data, source=f"{study.name}/{variant}"))
            out.append(f"`{variant}` seeds {', '.join(map(str, seeds))}: {core_h:.1f} core-hours "
                       f"(largest bed {grains:,} grains)")
    return out


DIFFS_CSV = "refinement_diffs.csv"  # each reduced variant's difference from each reference, by speed and quantity


def diffs_long(diffs: list[pd.DataFrame]) -> pd.DataFrame:
    """One row a (study, variant, reference, speed, quantity): the difference relative to the reference's mean, its
    standard error (NaN while either has one seed) and the seeds of both (what convergence.py's budget reads)."""
    rows = []
    for cmp in diffs:
        for _, r in cmp.iterrows():
            for q in QUANTITIES:
                rows.append({"study": r["study"], "variant": r["variant"], "reference": r["reference"], "v_c": r["v_c"],
                             "quantity": q, "diff": r[f"{q}_diff"], "se": r[f"{q}_se"], "within": r[f"{q}_within"],
                             "seeds_ref": r["seeds_ref"], "seeds": r["seeds"]})
    return pd.DataFrame(rows, columns=["study", "variant", "reference", "v_c", "quantity", "diff", "se", "within",
                                       "seeds_ref", "seeds"])


def report(df: pd.DataFrame, costs: pd.DataFrame, diffs: list | None = None) -> str:
    """The markdown; ``diffs`` (a list) receives each comparison's table."""
    diffs = [] if diffs is None else diffs
    body = [benchlib.rows_made_by(df)]
    for name, study in STUDIES.items():
        sdf = df[df["study"] == name] if len(df) else pd.DataFrame(columns=["variant", "seed"])
        body.append(f"\n## {name}\n\n{study.note}.  Seeds {', '.join(map(str, study.seeds))}; reference: "
                    f"`{study.reference}` ({study.variants[study.reference] or 'homogeneous, full'}).\n")
        body.append("| variant | [scene] | impacts | grains a seed (its beds) | core-s a seed (beds + impacts) | x reference "
                    "| seeds priced (at) | planes' layering | zones misplaced | force noise (1 ms) |")
        body.append("|---|---|---|---|---|---|---|---|---|---|")
        sc = costs[costs["study"] == name].set_index("variant")
        ref_per_seed = float(sc.loc[study.reference, "core_s_per_seed"])
        any_apart = False
        for variant, scene in study.variants.items():
            c = sc.loc[variant]
            n = int((sdf["variant"] == variant).sum())
            per_seed = float(c["core_s_per_seed"])
            ratio = per_seed / ref_per_seed
            # costs priced in another session than the reference's (another commit or day, whatever load each had)
            apart = variant != study.reference and (str(c["commit"]), str(c["date"])) != (
                str(sc.loc[study.reference, "commit"]), str(sc.loc[study.reference, "date"])) and math.isfinite(ratio)
            any_apart = any_apart or apart
            priced = f"{int(c['seeds_costed'])} (`{str(c['commit'])[:7]}`)" if c["seeds_costed"] else "0"
            body.append(f"| {variant} | {scene or '—'} | {n} | {fmt(c['grains_per_seed'], ',.0f')} "
                        f"| {fmt(per_seed, ',.0f')} | {fmt(ratio, '.2f')}{' (†)' if apart else ''} | {priced} | {fmt(c['layering'], '.3f')} "
                        f"| {fmt(100 * c['misplaced'], '.1f')}{'' if not math.isfinite(c['misplaced']) else ' %'} "
                        f"| {fmt(c['noise'], '.2f')} |")
        if any_apart:
            body.append("\n(†): the variant's and the reference's costs were priced in different sessions (commit and "
                        "date under 'seeds priced'), each under its own load; the ratio is indicative, the grains' ratio "
                        "is exact.")
        for reference in (study.reference, *study.also):
            cmp = compare(sdf, study, reference)
            body += differences_md(cmp, study, reference)
            if not cmp.empty:
                diffs.append(cmp.assign(study=name, reference=reference))
        todo = to_measure(study, sdf)
        if todo:
            body.append("\nNot measured yet (`campaign plan`'s cost model): " + "; ".join(todo) + ".")
    return benchlib.header("Reduced scenes against the homogeneous full scene") + "\n".join(body) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="run what is not done first")
    ap.add_argument("--study", action="append", choices=sorted(STUDIES), help="only these studies (repeatable)")
    ap.add_argument("--variants", default=None, help="run only these variants (comma-separated; 'none': no variant, "
                    "with --bulk the bulk tests alone)")
    ap.add_argument("--bulk", action="store_true", help="with --run: the bulk tests at the two grain sizes too")
    ap.add_argument("--seeds", default=None, help="with --run: only these of a study's seeds (e.g. 2,3 now and 4 in a "
                    "later session; the report gives each variant's seeds)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--write-spec", metavar="STUDY/VARIANT", default=None,
                    help="write bench/specs/refinement-STUDY-VARIANT.toml (a variant for a cluster) and stop")
    args = ap.parse_args(argv)
    if args.write_spec:
        name, _, variant = args.write_spec.partition("/")
        if name not in STUDIES or variant not in STUDIES[name].variants:
            raise SystemExit(f"--write-spec {args.write_spec}: allowed: " + ", ".join(
                f"{n}/{v}" for n, st in STUDIES.items() for v in st.variants))
        print(write_cluster_spec(STUDIES[name], variant).relative_to(benchlib.ROOT))
        return 0
    root = benchlib.runs_root(args.runs)
    studies = [STUDIES[s] for s in (args.study or STUDIES)]
    if args.run:
        only = set(args.variants.split(",")) - {"none"} if args.variants else None
        known = {v for st in studies for v in st.variants}
        allowed = sorted({seed for st in studies for seed in st.seeds})
        try:
            wanted = {int(x) for x in args.seeds.split(",")} if args.seeds else None
        except ValueError:
            wanted = {None}
        if wanted is not None and not wanted <= set(allowed):
            ap.error(f"--seeds {args.seeds}: whole numbers, comma-separated, of the studies' seeds: "
                     f"{', '.join(map(str, allowed))}")
        if only and only - known:
            ap.error(f"--variants {args.variants}: {', '.join(sorted(only - known))} not a variant of "
                     f"{', '.join(st.name for st in studies)}; allowed: {', '.join(sorted(known))}, none")
        for study in studies:
            for variant in study.variants:
                if only is not None and variant not in only:
                    continue
                missing = seeds_to_run(study, variant, root)
                seeds = [seed for seed in missing if wanted is None or seed in wanted]
                later = [seed for seed in missing if seed not in seeds]
                print(f"[{study.name} {variant}] " + (f"running seeds {seeds}" if seeds else
                      "every seed asked for measured (on disk or in the committed rows)")
                      + (f"; left for later {later}" if later else ""), flush=True)
                if not seeds:
                    continue
                data = variant_spec(study, variant)
                data["sweep"]["seed"] = seeds
                benchlib.run_spec_dict(data, root, args.jobs,
                                       log=lambda m, p=f"[{study.name} {variant}] ": print(p + m, flush=True),
                                       source=f"{study.name}/{variant}")
    fresh, planned = [], {}
    for study in STUDIES.values():
        for variant in study.variants:
            r, p = run_rows(study, variant, root)
            fresh += r
            planned.update(p)
    prov = benchlib.provenance()
    committed = benchlib.RESULTS / "refinement.csv"
    df = benchlib.keep_committed(pd.DataFrame(fresh).assign(**prov) if fresh else pd.DataFrame(), committed,
                                 planned, COORDS)
    bulk_fresh = run_bulk(root, args.jobs, execute=args.run and args.bulk)
    bulk = benchlib.keep_committed(bulk_fresh.assign(**prov) if len(bulk_fresh) else bulk_fresh, committed,
                                   bulk_keys(), BULK_COORDS)
    if df.empty and bulk.empty:
        print("nothing measured yet")
        return 1
    costs = costs_of(df, planned)
    benchlib.RESULTS.mkdir(parents=True, exist_ok=True)
    pd.concat([df, bulk], ignore_index=True).to_csv(committed, index=False)
    costs.to_csv(benchlib.RESULTS / COSTS_CSV, index=False)
    diffs = []
    text = report(df, costs, diffs) + bulk_md(bulk)
    diffs_long(diffs).to_csv(benchlib.RESULTS / DIFFS_CSV, index=False)
    (benchlib.RESULTS / "refinement.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
