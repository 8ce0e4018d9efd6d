#!/usr/bin/env python3
"""Speed against error: every fidelity level against the converged reference scene, and the paper.

    .venv/bin/python bench/ladder.py --run [--levels tiny,draft,standard,fine] [--jobs 2] [--runs DIR]
                                     [--naive-seconds 600]
    .venv/bin/python bench/ladder.py --only-report [--runs DIR]

Cases: the bronze R = 1.91 cm sphere into glass beads (Fig. 2's) at 1, 3 and 5 m/s, which set the
multi-fidelity corrections, and at 2 and 4 m/s, held out to test them; two replicate beds a case.
The reference is the scene converged along every axis within reach (``convergence.REFERENCE``: the
draft grains, the widest and deepest domain, the stiffest contacts and smallest step the
convergence study needed; the grain size is the axis that does not converge in reach, its trend in
bench/results/convergence.md).  Every level runs the same cases; each level's error is against the
reference's mean, with the seeds' standard errors, and beside it the error of d against the paper's
Fig. 2 line.  The corrections (science/corrections.py) are fitted on the three training speeds at
the draft level and validated on the two held-out ones.  The naive deck (the whole bucket, the
reference's grains, a fixed step of 0.05 of the Rayleigh time, no early stop, 0.5 s per impact)
runs for --naive-seconds and its cost is extrapolated.

Writes bench/results/ladder.csv, ladder.md, ladder.png, corrections_draft.json and
campaign/science/level_errors.json (each level's error against the reference, per speed: what `campaign report`
says of a campaign at that level); with --install-corrections, campaign/science/corrections/draft.json.
``--level-errors`` writes level_errors.json alone, from the committed ladder.csv.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import convergence
import numpy as np
import pandas as pd

import benchlib

import campaign
from campaign.kinds import render
from campaign.machine import Machine
from campaign.model.paper import fig2_line
from campaign.model.spec import parse_spec
from campaign.plan import make_plan, spec_fidelity
from campaign.run.local import run_plan
from campaign.rundir.identity import Namer
from campaign.rundir.store import read_meta, write_json
from campaign.science.corrections import CORRECTIONS_DIR, apply, build

QUANTITIES = ("d", "t_c", "a_peak", "a_stop")
LEVELS = ("tiny", "draft", "standard", "fine")
TRAIN_V = (1.0, 3.0, 5.0)
HELD_V = (2.0, 4.0)
SEEDS = (1, 2)
IMPACTOR = "bronze-sphere-1.9"
NAME = "ladder"
RUN_ROWS = benchlib.RESULTS / "ladder_runs.csv"  # one row a run, each with its case_key and provenance


def level_spec(level: str, speeds=TRAIN_V + HELD_V, seeds=SEEDS) -> dict:
    """One level's campaign.  A subset of the speeds or seeds names the same runs as the full set where the
    cases fall into the same beds (``subset_is_part_of_whole`` checks it), so a partial ladder resumes into
    the whole."""
    base = {"name": NAME, "fidelity": level if level != "reference" else "draft",
            "bed": {"material": "glass-beads", "container": "pvc-bucket"},
            "sweep": {"impactor": [IMPACTOR], "v_c": list(speeds), "g_eff": [9.81], "seed": list(seeds)},
            "run": {"max_retries": 2, "hang_timeout": 3600.0}}
    if level == "reference":
        scene = dict(convergence.REFERENCE)
        modulus = scene.pop("youngs_modulus", None)
        if scene.pop("full_width", False):
            base["bed"]["full_width"] = True
        base["scene"] = scene
        if modulus:
            base["bed"]["youngs_modulus"] = modulus
    return base


def specs(levels, speeds=TRAIN_V + HELD_V, seeds=SEEDS):
    return {lv: parse_spec(level_spec(lv, speeds, seeds), source="bench/ladder.py") for lv in [*levels, "reference"]}


def subset_is_part_of_whole(levels, speeds, seeds, version: str) -> list[str]:
    """The levels whose runs for ``speeds`` x ``seeds`` are not the runs of the whole ladder (their beds differ)."""
    name_of = Namer(version)
    whole, part = specs(levels), specs(levels, speeds, seeds)
    differ = []
    for lv in part:
        want = {(i.case.v_c, i.case.seed): name_of(i.params) for i in make_plan(whole[lv], version).impacts}
        got = {(i.case.v_c, i.case.seed): name_of(i.params) for i in make_plan(part[lv], version).impacts}
        if any(want.get(k) != v for k, v in got.items()):
            differ.append(lv)
    return differ


def run(levels, root: Path, jobs: int, speeds=TRAIN_V + HELD_V, seeds=SEEDS, reference: bool = True) -> None:
    machine = Machine.from_env()
    version = machine.version()
    for lv in subset_is_part_of_whole(levels, speeds, seeds, version):
        print(f"[{lv}] note: at these speeds the cases fall into other beds than in the whole ladder: "
              "these runs will not be part of it", flush=True)
    for lv, spec in specs(levels, speeds, seeds).items():  # the cheap levels first
        if lv == "reference" and not reference:
            continue
        t0 = time.time()
        s = run_plan(convergence.merged_plan([spec], version), version, root, machine, jobs=jobs, wait_lock=True,
                     log=lambda m: print(f"[{lv}] {m}", flush=True))
        print(f"[{lv}] {time.time() - t0:.0f} s, {len(s['attempted'])} run(s)", flush=True)


def collect(levels, root: Path, speeds=TRAIN_V + HELD_V, seeds=SEEDS) -> pd.DataFrame:
    rows = []
    planned = {}  # (level, v_c, seed) -> case_key
    for lv, spec in specs(levels, speeds, seeds).items():
        keys = benchlib.planned_case_keys(spec)
        planned.update({(lv, v, seed): k for (v, seed), k in keys.items()})
        df = campaign.results(spec, root)
        if df.empty:
            continue
        cdir = root / NAME
        beds = {r: read_meta(cdir / r)["params"]["bed_dir"] for r in df["run"]}
        served = pd.Series(list(beds.values())).value_counts()  # a bed's cost is shared by the impacts it serves
        for _, r in df.iterrows():
            imp = benchlib.cost_of(cdir / r["run"])
            bed = benchlib.cost_of(cdir / beds[r["run"]])
            rows.append({"level": lv, "v_c": r["v_c"], "seed": r["seed"], "run": r["run"], "n_grains": r["n_grains"],
                         "flags": r["flags"] if isinstance(r["flags"], str) else "",
                         "core_s": imp["core_seconds"] + bed["core_seconds"] / served[beds[r["run"]]],
                         "impact_psteps_per_core_s": imp["particle_steps_per_core_second"],
                         **{q: r[q] for q in QUANTITIES},
                         "case_key": keys.get((round(float(r["v_c"]), 6), int(r["seed"]))), **benchlib.provenance()})
    # the runs an earlier session measured and committed (ladder_runs.csv), for cases not on this disk
    return benchlib.keep_committed(pd.DataFrame(rows), RUN_ROWS, planned, ["level", "v_c", "seed"])


def errors(df: pd.DataFrame) -> pd.DataFrame:
    """Per level and speed: the mean over seeds, its error against the reference's mean, and d against Fig. 2."""
    agg = df.groupby(["level", "v_c"]).agg(
        **{f"{q}_mean": (q, "mean") for q in QUANTITIES}, **{f"{q}_se": (q, lambda x: x.std(ddof=1) / math.sqrt(len(x))
                                                                         if len(x) > 1 else math.nan) for q in QUANTITIES},
        n=("d", "count"), core_s=("core_s", "median"), grains=("n_grains", "median"),  # n: measured runs
        flags=("flags", lambda x: ",".join(sorted({f for v in x if isinstance(v, str) for f in v.split(",") if f})))
    ).reset_index()
    cost = _here(df).groupby(["level", "v_c"]).core_s.median()  # one host's costs where it has any
    agg["core_s"] = [cost.get((r.level, r.v_c), r.core_s) for _, r in agg.iterrows()]
    ref = agg[agg.level == "reference"].set_index("v_c")
    for q in QUANTITIES:
        agg[f"err_{q}"] = [r[f"{q}_mean"] / ref.loc[r.v_c, f"{q}_mean"] - 1 if r.v_c in ref.index else math.nan
                           for _, r in agg.iterrows()]
        agg[f"err_{q}_se"] = [abs(r[f"{q}_mean"] / ref.loc[r.v_c, f"{q}_mean"]) * math.hypot(
            _rel(r[f"{q}_se"], r[f"{q}_mean"]), _rel(ref.loc[r.v_c, f"{q}_se"], ref.loc[r.v_c, f"{q}_mean"]))
            if r.v_c in ref.index and (np.isfinite(r[f"{q}_se"]) or np.isfinite(ref.loc[r.v_c, f"{q}_se"]))
            else math.nan for _, r in agg.iterrows()]  # NaN: one seed on both sides, no scatter to say
    agg["err_d_paper"] = agg["d_mean"] / fig2_line(agg["v_c"]) - 1
    return agg


def _here(df: pd.DataFrame) -> pd.DataFrame:
    """The rows collected from runs on this disk (a row kept from the committed record has no run folder, and
    its costs are of the host that measured it): costs and throughputs are compared on one host where it can."""
    if "run" not in df.columns:
        return df.iloc[0:0]
    return df[df["run"].notna() & (df["run"].astype(str) != "")]


def _rel(se, v) -> float:
    return float(se / v) if np.isfinite(se) and v else 0.0


def corrections(df: pd.DataFrame, install: bool) -> tuple[dict | None, pd.DataFrame]:
    """Draft -> reference corrections from the training speeds, and their errors on the held-out ones."""
    draft, ref = df[df.level == "draft"].copy(), df[df.level == "reference"].copy()
    for frame in (draft, ref):
        frame["impactor"], frame["g_eff"] = IMPACTOR, 9.81
    train = draft[draft.v_c.isin(TRAIN_V)]
    if train.empty or ref[ref.v_c.isin(TRAIN_V)].empty:
        return None, pd.DataFrame()
    corr = build(train, ref[ref.v_c.isin(TRAIN_V)], "draft",
                 {**benchlib.provenance(), "cases": f"{IMPACTOR} at {list(TRAIN_V)} m/s, seeds {sorted(set(map(int, train.seed)))}",
                  "reference_seeds": sorted(set(map(int, ref[ref.v_c.isin(TRAIN_V)].seed))),
                  "reference": convergence.REFERENCE})
    held = apply(draft[draft.v_c.isin(HELD_V)], corr)
    rows = []
    ref_mean = ref.groupby("v_c")[list(QUANTITIES)].mean()
    for v, g in held.groupby("v_c"):
        if v not in ref_mean.index:
            continue
        row = {"v_c": v}
        for q in QUANTITIES:
            row[f"raw_{q}"] = g[q].mean() / ref_mean.loc[v, q] - 1
            row[f"corrected_{q}"] = g[f"{q}_corrected"].mean() / ref_mean.loc[v, q] - 1
            row[f"corrected_{q}_err"] = g[f"{q}_corrected_err"].mean() / ref_mean.loc[v, q]
        rows.append(row)
    held_df = pd.DataFrame(rows)
    passed = validated(held_df)
    corr["validation"] = {"held_out_v_c": [float(v) for v in held_df.get("v_c", [])], "validated": passed,
                          "rule": VALIDATION_RULE, "errors": held_df.to_dict("records")}
    write_json(benchlib.RESULTS / "corrections_draft.json", corr)
    keep = [q for q, ok in passed.items() if ok]
    if install and keep:  # only the quantities whose corrections held on the cases that did not set them
        CORRECTIONS_DIR.mkdir(parents=True, exist_ok=True)
        write_json(CORRECTIONS_DIR / "draft.json", {**corr, "quantities": {q: corr["quantities"][q] for q in keep}})
    elif install:
        print("corrections not installed: none holds on the held-out speeds (" + VALIDATION_RULE + ")")
    return corr, held_df


VALIDATION_RULE = ("at every held-out speed the corrected draft's value lies within its stated uncertainty of the "
                   "reference's and within 10 % of it")


def validated(held: pd.DataFrame) -> dict[str, bool]:
    """Per quantity: does its correction hold on the cases that did not set it?  Every held-out speed, the corrected
    value within its stated uncertainty of the reference and within 10 % (a correction stating +-50 % is no estimate)."""
    if held.empty or set(held.v_c) != set(HELD_V):
        return {q: False for q in QUANTITIES}
    return {q: bool(all(abs(r[f"corrected_{q}"]) <= min(r[f"corrected_{q}_err"], 0.10) for _, r in held.iterrows()))
            for q in QUANTITIES}


def flag_summary(rows: pd.DataFrame) -> str:
    """The flags a level's cases raised, each with the speeds it was raised at ('-': none)."""
    seen: dict[str, list[str]] = {}
    for _, r in rows.iterrows():
        for f in filter(None, str(r["flags"]).split(",")):  # errors() joins each case's flags into one string
            seen.setdefault(f, []).append(f"{r.v_c:g}")
    return "; ".join(f"{f} ({', '.join(v)} m/s)" for f, v in seen.items()) or "-"


def grain_level_line(path: Path, naive: dict | None) -> str:
    """The level converged in grain size (bench/convergence.py's grain_level: the cheapest point of the standard
    level's grain-size axis within 5 % of the truth extrapolated to the paper's beads), its cost and speed-up over
    the naive deck of the same grains (the whole bucket homogeneous at that R/d, at the naive deck's measured
    throughput); or, while the axis cannot name one, why not.  The reference above is converged in every axis but
    the grain size: this is that axis' answer."""
    g = pd.read_csv(path) if path.exists() else pd.DataFrame()
    axis = f"`{convergence.GRAIN_AXIS}` (bench/results/convergence.md)"
    if g.empty:
        return (f"Converged in grain size: not yet named; the axis {axis} needs three points at every speed for a "
                "truth to measure against.")
    best, converged = convergence.pick_grain_level(g)
    _, costs = convergence.level_scorecard(best["x"])
    short = g[convergence.is_provisional(g)]
    so_far = "".join(f" R/d {r['x']:g}, short of its seeds ({r['seeds']} so far), is {100 * r['worst_error']:+.1f} % off "
                     f"in {r['worst_at']}, {r['core_h_per_case']:.2f} core-hours per case: provisional, not named."
                     for _, r in short.iterrows())
    paper = (f" Fig. 2 and the held-out spheres at it: {sum(costs.values()):.0f} core-hours by the plan (the command "
             "in bench/results/convergence.md).")
    speed = ""
    if naive and naive.get("particle_steps_per_core_s"):
        same = naive_estimate("any", naive["particle_steps_per_core_s"], best["x"])
        speed = (f", {same['core_s_per_case_extrapolated'] / (3600 * best['core_h_per_case']):.0f}x faster than the "
                 f"naive deck of the same grains ({same['grains']:,} in the whole bucket, "
                 f"{same['core_s_per_case_extrapolated'] / 3600:.0f} core-hours a case)")
    cost = f"{best['core_h_per_case']:.2f} core-hours per case{speed}"
    if not converged:
        return (f"Converged in grain size: no point of {axis} is within {100 * convergence.GRAIN_TOLERANCE:g} % of the "
                f"truth extrapolated to the paper's beads; the closest, R/d {best['x']:g}, is "
                f"{100 * best['worst_error']:+.1f} % off in {best['worst_at']}, {cost}." + paper + so_far)
    return (f"Converged in grain size: **standard at R/d {best['x']:g}** as {axis} runs it (quarter sector, refined "
            f"cup), worst error {100 * best['worst_error']:+.1f} % ({best['worst_at']}) against the truth extrapolated "
            f"to the paper's beads, {cost}." + paper + so_far)


def report(agg: pd.DataFrame, naive: dict | None, held: pd.DataFrame, passed: dict[str, bool] | None = None,
           rows: pd.DataFrame | None = None) -> str:
    """The ladder's markdown; ``passed``: the corrections' per-quantity validation (``validated(held)``);
    ``rows``: the per-run rows (their provenance is listed)."""
    lines = [benchlib.header("Speed against error: the fidelity ladder against the converged reference"),
             benchlib.rows_made_by(rows if rows is not None else pd.DataFrame()),
             *_row_notes(rows),
             f"Cases: {IMPACTOR} into glass beads at {', '.join(f'{v:g}' for v in sorted(set(agg.v_c)))} m/s, "
             f"{int(agg.n.max())} replicate bed(s) each. Reference: the draft scene with {convergence.REFERENCE} (converged "
             "along each axis but the grain size, bench/results/convergence.md). Errors: level mean over seeds "
             "against the reference mean, +/- the combined standard error; 'paper' is d against Fig. 2's line "
             "(0.0189 v_c + 0.0185). Cost: core-seconds per case, the impact and its share of the bed (the median "
             "over the runs on this disk where a case has any, so that costs and their ratios are of one host; "
             "kept rows' costs only where none is).\n",
             "The reference has run at " + ", ".join(
                 f"{v:g} m/s ({int(n)} seed{'s' if n > 1 else ''})" for v, n in
                 agg[agg.level == "reference"].set_index("v_c")["n"].items()) +
             "; every level's error is over those cases only (the others' cells are '-').\n",
             "| level | grains | core-s per case | median err d | max err d | median err t_c | max err t_c | "
             "median err a_peak | median err a_stop | d vs paper (median) | flags | speed-up over naive |",
             "|" + "---|" * 12]
    levels = [lv for lv in (*LEVELS, "reference") if lv in set(agg.level)]
    naive_cs = naive.get("core_s_per_case_extrapolated") if naive else None
    summary = {}
    for lv in levels:
        s = agg[agg.level == lv]
        cs = float(s.core_s.median())
        med = {q: float(np.nanmedian(np.abs(s[f"err_{q}"]))) for q in QUANTITIES}
        mx = {q: float(np.nanmax(np.abs(s[f"err_{q}"]))) if s[f"err_{q}"].notna().any() else math.nan for q in ("d", "t_c")}
        summary[lv] = (cs, med, mx)
        speed = f"{naive_cs / cs:.0f}x" if naive_cs and cs else "-"
        ref_note = " (the reference)" if lv == "reference" else ""
        lines.append(f"| {lv}{ref_note} | {int(s.grains.median()):,} | {cs:.0f} | {100 * med['d']:.1f} % | "
                     f"{100 * mx['d']:.1f} % | {100 * med['t_c']:.1f} % | {100 * mx['t_c']:.1f} % | "
                     f"{100 * med['a_peak']:.1f} % | {100 * med['a_stop']:.1f} % | "
                     f"{100 * float(np.nanmedian(s.err_d_paper)):+.0f} % | {flag_summary(s)} | {speed} |")
    models = benchlib.RESULTS / "models.csv"
    mdf = pd.read_csv(models) if models.exists() else pd.DataFrame()
    if not mdf.empty and "reference_level" in mdf and set(mdf.reference_level) == {"reference"}:
        lines += ["", "Reduced-order models against the reference's own runs (bench/models_ladder.py: each case "
                  "predicted by the model calibrated on the others):", "",
                  "| model | cases | median err d | max err d | median err t_c | max err t_c | time per case |",
                  "|---|---|---|---|---|---|---|"]
        for m, g in mdf.groupby("level"):
            lines.append(f"| {m} | {len(g)} | {100 * g.err_d.median():.1f} % | {100 * g.err_d.max():.1f} % | "
                         f"{100 * g.err_t_c.median():.1f} % | {100 * g.err_t_c.max():.1f} % | "
                         f"{1e3 * g.time_per_case_s.median():.2g} ms |")
    lines += ["", "Per speed (error against the reference, +/- its standard error):", "",
              "| level | v_c (m/s) | d | t_c | a_peak | a_stop | d vs paper |", "|---|---|---|---|---|---|---|"]
    for _, r in agg.sort_values(["level", "v_c"]).iterrows():
        cells = [(f"{100 * r[f'err_{q}']:+.1f} +/- {100 * r[f'err_{q}_se']:.1f} %" if np.isfinite(r[f"err_{q}_se"])
                  else f"{100 * r[f'err_{q}']:+.1f} % (one seed)") if np.isfinite(r[f"err_{q}"]) else "-"
                 for q in QUANTITIES]
        lines.append(f"| {r.level} | {r.v_c:g} | " + " | ".join(cells) + f" | {100 * r.err_d_paper:+.0f} % |")
    candidates = [lv for lv in levels if lv != "reference"]

    def cost_note(lv):  # its cost, its speed-up over the naive deck, and the cases its errors are over
        speeds = sorted(agg[(agg.level == lv) & agg.err_d.notna()].v_c)
        speed = f", {naive_cs / summary[lv][0]:.0f}x faster than the naive deck" if naive_cs else ""
        return (f"{summary[lv][0]:.0f} core-s per case{speed} (its errors over "
                f"{', '.join(f'{v:g}' for v in speeds)} m/s)")

    for stat, idx in (("median", 1), ("max", 2)):
        ok = [lv for lv in candidates if summary[lv][idx]["d"] <= 0.05 and summary[lv][idx]["t_c"] <= 0.05]
        if ok:
            lv = min(ok, key=lambda x: summary[x][0])
            lines.append(f"\nCheapest level within 5 % of the reference in d and t_c ({stat} over the cases): **{lv}**, "
                         f"{cost_note(lv)}.")
        elif candidates:
            lv = min(candidates, key=lambda x: max(summary[x][idx]["d"], summary[x][idx]["t_c"]))
            lines.append(f"\nNo level is within 5 % of the reference in d and t_c ({stat} over the cases); the closest, "
                         f"**{lv}** ({100 * summary[lv][idx]['d']:.1f} % in d, {100 * summary[lv][idx]['t_c']:.1f} % "
                         f"in t_c), {cost_note(lv)}.")
    for q in ("d", "t_c"):  # each alone, median over the cases
        ok = [lv for lv in candidates if summary[lv][1][q] <= 0.05]
        best = min(ok, key=lambda x: summary[x][0]) if ok else None
        lines.append(f"\nIn {q} alone (median over the cases): " + (
            f"cheapest within 5 % **{best}**, {cost_note(best)}." if best else "no level within 5 %."))
    lines.append("\n" + grain_level_line(benchlib.RESULTS / "convergence_grain_level.csv", naive))
    if not held.empty:
        lines += ["", "**Multi-fidelity corrections** (draft -> reference, fitted at "
                  f"{', '.join(f'{v:g}' for v in TRAIN_V)} m/s, tested at the held-out "
                  f"{', '.join(f'{v:g}' for v in HELD_V)} m/s; bench/results/corrections_draft.json):", "",
                  "| v_c (m/s) | quantity | draft's error | corrected draft's error | its stated uncertainty |",
                  "|---|---|---|---|---|"]
        for _, r in held.iterrows():
            for q in QUANTITIES:
                lines.append(f"| {r.v_c:g} | {q} | {100 * r[f'raw_{q}']:+.1f} % | {100 * r[f'corrected_{q}']:+.1f} % | "
                             f"+/- {100 * r[f'corrected_{q}_err']:.1f} % |")
        passed = passed if passed is not None else validated(held)
        ok = [q for q in QUANTITIES if passed[q]]
        lines.append(f"\nValidated (the rule: {VALIDATION_RULE}): **{', '.join(ok) if ok else 'none'}**; not validated: "
                     f"{', '.join(q for q in QUANTITIES if not passed[q]) or 'none'}. Only validated quantities are "
                     "installed (`--install-corrections` -> campaign/science/corrections/draft.json, used by "
                     "`campaign results SPEC --corrected`).")
    if naive and "steps_done" in naive:
        lines.append(f"\nNaive deck: {naive['grains']:,} grains in the whole bucket, dt {naive['timestep']:.2e} s, 0.5 s "
                     f"per impact; {naive['steps_done']} settling steps measured in {naive['wall_measured_s']:.0f} s on "
                     f"{naive['ranks']} ranks ({naive['particle_steps_per_core_s']:.3g} particle-steps per core-second); "
                     f"extrapolated {naive['core_s_per_case_extrapolated'] / 3600:.1f} core-hours per case.")
    elif naive:
        lines.append(f"\nNaive deck (not run: estimated): the reference's grains in the whole bucket ({naive['grains']:,}), "
                     f"a fixed step of 0.05 Rayleigh times ({naive['timestep']:.2e} s), 0.5 s per impact, no early stop: "
                     f"{naive['particle_steps_total']:.3g} particle-steps for the settling and the impacts of a campaign, "
                     f"at {naive['basis']} ({naive['particle_steps_per_core_s']:.3g} particle-steps per core-second) "
                     f"{naive['core_s_per_case_extrapolated'] / 3600:.1f} core-hours per case.")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ the naive deck

def _row_notes(rows) -> list[str]:
    """What a row kept from a record (not collected from runs on disk) says of itself, once per level."""
    if rows is None or "note" not in rows.columns:
        return []
    noted = rows[rows["note"].notna() & (rows["note"].astype(str) != "")]
    return [f"Rows of `{lv}`: {note}.\n" for (lv, note), _ in noted.groupby(["level", "note"], sort=False)]


def naive_params(version: str, r_over_d: float | None = None):
    """The reference's grains (or grains at ``r_over_d``) in the real, full PVC bucket, a fixed conservative step, no
    early stop."""
    data = level_spec("reference")
    if r_over_d is not None:
        data["scene"] = {**data.get("scene", {}), "r_over_d": float(r_over_d)}
    spec = parse_spec(data, source="bench/ladder.py")
    fid = spec_fidelity(spec)
    naive_fid = replace(fid, name="naive", wall_factor=1e6, wall_depth_factor=0.0, bottom_factor=1e6,
                        dt_fraction=0.05, duration_factor=1e6)
    plan = make_plan(spec, version, fidelity=naive_fid)
    bed = plan.beds[0].params
    steps_impact = int(math.ceil(0.5 / plan.impacts[0].params.timestep))
    return plan, bed, steps_impact


def naive_estimate(version: str, rate: float, r_over_d: float | None = None) -> dict:
    """The naive deck's cost at a measured throughput (particle-steps per core-second of the reference's own
    impacts: dense, in contact, so not flattering to the naive deck as a settling phase's would be); of the
    reference's grains, or of grains at ``r_over_d`` (the deck a user would write for that grain size)."""
    plan, bed, steps_impact = naive_params(version, r_over_d)
    n = bed.n_grains_estimate
    settle_steps = bed.max_settle_steps / 3.0  # the deck's cap is 3x the settling estimate
    total = n * (settle_steps + len(plan.impacts) * steps_impact)
    return {"of": "reference" if r_over_d is None else f"R/d {r_over_d:g}", "grains": n, "timestep": bed.timestep, "bed_radius": bed.bed_radius,
            "settle_steps": settle_steps, "impact_steps_each": steps_impact, "particle_steps_total": total,
            "particle_steps_per_core_s": rate, "basis": "the reference's measured impact throughput",
            "core_s_per_case_extrapolated": total / rate / len(plan.impacts), **benchlib.provenance()}


def run_naive(version: str, seconds: float, ranks: int, root: Path) -> dict:
    plan, bed, steps_impact = naive_params(version)
    folder = root / "ladder-naive" / "bed-naive"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in render(bed).items():
        # progress every 50 steps, so that a few minutes measure the throughput
        text = "\n".join("thermo 50" if ln.startswith("thermo ") and ln.split()[1].isdigit() else ln
                         for ln in text.splitlines()) + "\n"
        (folder / name).write_text(text)
    cmd = Machine.from_env().command("in.bed", ranks)
    t0 = time.time()
    with open(folder / "stdout.txt", "wb") as out:
        proc = subprocess.Popen(cmd, cwd=folder, stdout=out, stderr=subprocess.STDOUT)
        t_inserted = None
        while proc.poll() is None:
            time.sleep(2)
            if t_inserted is None and b"CAMPAIGN inserted" in (folder / "stdout.txt").read_bytes():
                t_inserted = time.time()
            if (t_inserted is not None and time.time() - t_inserted > seconds) or time.time() - t0 > 4 * seconds + 3600:
                break
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    wall = time.time() - t0
    steps_done, cpu, after = 0, 0.0, False
    for line in (folder / "stdout.txt").read_text(errors="replace").splitlines():
        if line.startswith("CAMPAIGN inserted"):
            after = True
            continue
        parts = line.split()
        if after and len(parts) == 4 and parts[0].isdigit() and parts[1].isdigit():
            steps_done, cpu = int(parts[0]) - 1, float(parts[3])
    n = bed.n_grains_estimate
    rate = steps_done * n / (cpu * ranks) if steps_done and cpu > 0 else math.nan
    settle_steps = bed.max_settle_steps / 3.0  # the deck's cap is 3x the settling estimate
    total = n * (settle_steps + len(plan.impacts) * steps_impact)
    return {"of": "reference", "grains": n, "timestep": bed.timestep, "bed_radius": bed.bed_radius, "steps_done": steps_done,
            "wall_measured_s": wall, "ranks": ranks, "particle_steps_per_core_s": rate, "settle_steps": settle_steps,
            "impact_steps_each": steps_impact, "particle_steps_total": total,
            "core_s_per_case_extrapolated": total / rate / len(plan.impacts) if rate == rate else math.nan,
            **benchlib.provenance()}


def plot(agg: pd.DataFrame, naive: dict | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, q in zip(axes, ("d", "t_c")):
        for lv in (*LEVELS, "reference"):
            s = agg[agg.level == lv]
            if s.empty:
                continue
            if lv == "reference":
                ax.axvline(float(s.core_s.median()), color="k", ls="-.", lw=1.2, label="reference (its cost)")
                continue
            ax.errorbar(s.core_s, 100 * s[f"err_{q}"].abs().clip(lower=0.05), yerr=100 * s[f"err_{q}_se"].fillna(0),
                        fmt="o", capsize=2, label=lv)
        if q == "d":
            s = agg[agg.level == "reference"]
            if not s.empty:
                ax.scatter(s.core_s, 100 * s.err_d_paper.abs(), marker="x", color="purple", label="reference vs paper's Fig. 2")
        if naive and np.isfinite(naive.get("core_s_per_case_extrapolated", math.nan)):
            ax.axvline(naive["core_s_per_case_extrapolated"], color="purple", ls=":", label="naive deck (extrapolated)")
        ax.axhline(5, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("core-seconds per case")
        ax.set_ylabel(f"|error of {q}| against the reference (%)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


LEVEL_ERRORS = benchlib.ROOT / "campaign" / "science" / "level_errors.json"


def write_level_errors(agg: pd.DataFrame) -> None:
    """Each level's error against the reference and the paper, per speed, with the ladder's provenance."""
    levels: dict[str, dict] = {}
    for r in agg.sort_values(["level", "v_c"]).itertuples():
        if r.level == "reference":
            continue
        levels.setdefault(r.level, {})[f"{r.v_c:g}"] = {
            "seeds": int(r.n), "d": r.err_d, "d_se": r.err_d_se, "t_c": r.err_t_c, "t_c_se": r.err_t_c_se,
            "d_vs_paper": r.err_d_paper}
    first = agg.iloc[0]
    out = {"impactor": IMPACTOR, "material": "glass-beads", "container": "pvc-bucket",
           "what": "relative error of each level's mean over replicate beds against the reference scene's mean "
                   "(converged along every axis but the grain size), +/- the combined standard error; d_vs_paper: "
                   "the level's d against Fig. 2's line (bench/results/ladder.md)",
           "reference": dict(convergence.REFERENCE),
           "provenance": {"source": "bench/results/ladder.csv", "commit": str(first["commit"]),
                          "date": str(first["date"]), "host": str(first["host"]), "command": benchlib.shown_command(shlex.split(str(first["command"])))},
           "levels": levels}
    LEVEL_ERRORS.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {LEVEL_ERRORS.relative_to(benchlib.ROOT)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="store_true")
    ap.add_argument("--only-report", action="store_true")
    ap.add_argument("--levels", default="tiny,draft,standard")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=None)
    ap.add_argument("--naive-seconds", type=float, default=0.0, help="measure the naive deck this long (0: reuse)")
    ap.add_argument("--install-corrections", action="store_true")
    ap.add_argument("--speeds", default=",".join(f"{v:g}" for v in TRAIN_V + HELD_V),
                    help="impact speeds (m/s): a subset runs part of the ladder (said where its beds differ)")
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS), help="replicate beds")
    ap.add_argument("--levels-only", action="store_true", help="with --run: run the levels, not the reference")
    ap.add_argument("--level-errors", action="store_true",
                    help="only write campaign/science/level_errors.json from bench/results/ladder.csv")
    args = ap.parse_args()
    if args.level_errors:
        write_level_errors(pd.read_csv(benchlib.RESULTS / "ladder.csv"))
        return 0
    levels = [lv for lv in args.levels.split(",") if lv]
    speeds = tuple(float(v) for v in args.speeds.split(",") if v)
    seeds = tuple(int(v) for v in args.seeds.split(",") if v)
    root = benchlib.runs_root(args.runs)
    if args.run:
        run(levels, root, args.jobs, speeds, seeds, reference=not args.levels_only)
    naive_path = benchlib.RESULTS / "naive.json"
    if args.naive_seconds > 0:
        naive_path.write_text(json.dumps(run_naive(Machine.from_env().version(), args.naive_seconds, 2, root), indent=1))
    naive = json.loads(naive_path.read_text()) if naive_path.exists() else None
    if naive and naive.get("of") != "reference":
        naive = None  # measured for another scene than this reference
    df = collect(levels, root, speeds, seeds)
    if df.empty or "reference" not in set(df.level):
        print("the reference scene has not run yet")
        return 1
    if naive is None:
        ref = df[df.level == "reference"]
        here = _here(ref)
        rate = float((here if len(here) else ref).impact_psteps_per_core_s.median())
        naive = naive_estimate(Machine.from_env().version(), rate)
    df.to_csv(RUN_ROWS, index=False)
    agg = errors(df)
    corr, held = corrections(df, args.install_corrections)
    benchlib.write_csv(benchlib.RESULTS / "ladder.csv", agg.to_dict("records"))
    write_level_errors(agg.assign(**benchlib.provenance()))  # stamped as ladder.csv is (its rows: ladder_runs.csv)
    plot(agg, naive, benchlib.RESULTS / "ladder.png")
    text = report(agg, naive, held, corr["validation"]["validated"] if corr else None, df)
    (benchlib.RESULTS / "ladder.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
