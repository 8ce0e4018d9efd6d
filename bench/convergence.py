#!/usr/bin/env python3
"""Convergence, one reduction at a time: each axis of the scene varied alone from the draft scene.

    .venv/bin/python bench/convergence.py --run [--study radius,modulus,...] [--values 6] [--jobs 2] [--runs DIR]
    .venv/bin/python bench/convergence.py --only-report [--runs DIR]

Subjects: Fig. 2's case (bronze R = 1.91 cm into glass beads, v_c = 1, 3, 5 m/s) and the disk
(bronze R = 1 cm, 10 g; 0.3 and 2.5 m/s).  The base is the draft scene, every knob pinned here
(``BASE``) so that a later change of the draft level's defaults does not move this study.  Each
axis varies alone:

    radius    bed radius 3 R, 4.5 R, 6 R, the bucket's real wall (14.25 cm)
    depth     bed depth below the predicted d: 1 R, 2 R, 3.5 R, the real fill (25 cm)
    modulus   the grains' DEM modulus 5e7, 2e8, 1e9, 5e9 Pa (impactor and wall scaled alike;
              above 1e9 Pa LIGGGHTS needs hard_particles, which the deck sets); the step follows
              the modulus (the level's fraction of the Rayleigh and Hertz times)
    timestep  fraction of min(Rayleigh, Hertz) 0.25, 0.1, 0.05
    settle    settled below a mean grain KE of 1e-4, 1e-5, 1e-6 m g d
    bins      size bins 3, 6 (polydispersity resolved finer)
    mesh      icosphere level 3 (1280 faces), 4 (5120)
    grains    R / d_mean 4.5, 6, 9 in the narrowest domain the radius study shows converged
              (``--grain-wall``, default 4.5 R); R/d = 12 and the real beads go to bench/specs/
              for a cluster

Replicate beds (``sweep.seed``) give the scatter: three seeds where a change is near it.  Every
study point is a campaign named "convergence" in one folder, so a run shared by two studies
(the base scene is in all of them) runs once.  Resumable: a rerun does only what is missing, on disk
or in the committed convergence.csv (a row stands while its case is planned unchanged), so an axis can
run one a session on whatever machine.

Writes bench/results/convergence.csv (one row a run, with commit, LIGGGHTS version, host and
command), convergence.md (per axis and quantity: mean +/- standard error over the seeds, the
change against the last point, converged or the trend, an extrapolation where three points
allow) and convergence.png.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

import benchlib

import campaign
from campaign.machine import Machine
from campaign.model.catalog import CONTAINERS
from campaign.model.scene import FIDELITY
from campaign.model.spec import parse_spec, spec_toml
from campaign.plan import Plan, make_plan
from campaign.read.status import plan_rows
from campaign.run.local import run_plan
from campaign.rundir.store import read_json, read_meta
from campaign.science import scorecard as paper

QUANTITIES = ("d", "t_c", "a_peak", "a_stop")
BASE = {"r_over_d": 4.5, "wall_factor": 3.0, "bottom_factor": 2.0, "dt_fraction": 0.25, "settle_ke": 1e-4,
        "n_size_bins": 3, "mesh_level": 3}  # an explicit wall_factor: the bed's radius is wall_factor R
BASE_MODULUS = 5e7
# The reference: the draft scene converged along every axis within reach (this study's findings; the
# grain size is the axis that does not converge in reach: its trend is reported instead)
REFERENCE = {**BASE, "wall_factor": 6.0, "bottom_factor": 3.5, "dt_fraction": 0.1, "settle_ke": 1e-6,
             "n_size_bins": 6, "mesh_level": 4, "youngs_modulus": 2e8}
SUBJECTS = {
    "sphere": {"impactor": "bronze-sphere-1.9", "v_c": [1.0, 3.0, 5.0], "R": 0.0191},
    "disk": {"impactor": "bronze-disk-1.0", "v_c": [0.3, 2.5], "R": 0.010},
}
REAL = "real"
P_RANGE = (0.25, 4.0)  # exponents tried by the extrapolation


# The reductions the grain-size axis of the standard level runs with (docs/scene-model.md, "Reduced scenes"): a
# quarter sector, and one zone of 2x coarser grains beyond a cup 1.75 R wide reaching 0.75 R below the deepest
# predicted depth: the refinement bench/results/refinement.md validated (a second, 4x coarser zone is not validated).
GRAIN_REDUCTION = {"sector": 90.0, "refine_steps": 1, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75}


@dataclass(frozen=True)
class Axis:
    name: str
    key: str  # a [scene] key, or "youngs_modulus" ([bed]), "full_width" / "real fill" for REAL
    values: tuple
    unit: str
    resolution: str  # how the value maps to h (-> 0 converged) for extrapolation: "inverse", "direct", "none"
    seeds: tuple[int, ...] = (1, 2, 3)
    subjects: tuple[str, ...] = ("sphere", "disk")
    note: str = ""
    disk_values: tuple | None = None  # the disk's values where they differ (a 1 cm disk's real wall is 14 R)
    late: tuple = ()  # values run after every other axis (the costliest points)
    level: str = ""  # the axis varies from this fidelity level as users run it ("": from BASE, the old draft)
    scene: tuple = ()  # ((key, value), ...): the level's [scene] overrides every point of the axis shares
    point_scene: tuple = ()  # ((value, ((key, v), ...)), ...): what some points add to it

    def scene_at(self, value) -> dict:
        """The [scene] of the point at ``value``: the axis' own, what the point adds, and the knob."""
        return {**dict(self.scene), **dict(dict(self.point_scene).get(value, ())), self.key: value}

    def values_for(self, subject: str) -> tuple:
        return self.disk_values if subject == "disk" and self.disk_values is not None else self.values


# The finest points' beds settle at the floor of the beads' rolling model: their fine cup never comes below the
# threshold (the cdt model stirs grains at rest: bench/results/settle_floor.md), so past 4x its minimum steps a bed is
# settled below 10x it.  The coarser points' beds all settled by the threshold before 4x (at most 3.36x: the same
# beds with this rule, step for step; tests/test_settle_floor.py).
FINE_FLOOR = (("settle_floor", 10.0), ("settle_floor_after", 4.0))
# A second coarser zone (refine_steps 2, 4x grains beyond the 2x shell: R/d 12's bed 53,818 grains instead of
# 96,727) was tried for them and is not used: fine grains strayed onto its coarse surface rattle there and hold any
# zone's check, by mass or in place, and at R/d 6 it moved d by -9.0 +/- 1.1 % at 5 m/s (docs/scene-model.md).  A
# point that grades beyond its axis would be drawn within what refinement.md measured of it (``grading_bias``).

AXES = {a.name: a for a in (
    Axis("radius", "wall_factor", (3.0, 4.5, 6.0, REAL), "R", "inverse", disk_values=(3.0, 4.5, 6.0, 9.0),
         note="bed radius = value x R + d_max; real: the PVC bucket's wall (14.25 cm; for the 1 cm disk 14 R, "
              "415k grains: 9 R instead)"),
    Axis("depth", "bottom_factor", (1.0, 2.0, 3.5, REAL), "R", "inverse", seeds=(1, 2, 3),
         note="bed depth = predicted d + value x R; real: the bucket's 25 cm fill"),
    Axis("modulus", "youngs_modulus", (5e7, 2e8, 1e9), "Pa", "inverse", seeds=(1, 2, 3), late=(5e9,),
         note="grains' DEM Young's modulus; impactor and wall scaled by the same factor"),
    Axis("timestep", "dt_fraction", (0.25, 0.1, 0.05), "of min(T_R, T_H)", "direct", seeds=(1, 2, 3),
         note="time step as a fraction of min(Rayleigh, Hertz) times; three seeds: the changes are near the scatter"),
    Axis("settle", "settle_ke", (1e-4, 1e-5, 1e-6), "m g d", "direct", seeds=(1, 2, 3)),
    Axis("bins", "n_size_bins", (3, 6), "bins", "inverse", seeds=(1, 2, 3)),
    Axis("mesh", "mesh_level", (3, 4), "level", "none", seeds=(1, 2, 3)),
    Axis("grains", "r_over_d", (4.5, 6.0, 9.0), "R/d_mean", "inverse", seeds=(1, 2)),
    Axis("grains-standard", "r_over_d", (4.5, 6.0, 9.0, 12.0), "R/d_mean near the impactor", "inverse",
         seeds=(1, 2, 3), subjects=("sphere",), level="standard", scene=tuple(sorted(GRAIN_REDUCTION.items())),
         late=(18.0,), point_scene=tuple((v, FINE_FLOOR) for v in (12.0, 18.0)),
         note="the grain size at the standard level (the one to compare with the paper) as users run it, with the "
              "catalogue's glass beads (no beads calibrated on measured contacts exist: their issue is blocked), in a "
              "quarter sector with the level's grains in a cup around the impactor's path and coarser beyond "
              "(GRAIN_REDUCTION; their error against the homogeneous full scene: bench/results/refinement.md)"),
)}
ORDER = ("radius", "modulus", "depth", "timestep", "settle", "bins", "mesh", "grains", "grains-standard")


def point_spec(subject: str, axis: Axis, value, grain_wall: float | None = None) -> dict:
    """The spec of one study point (all seeds of it): the draft base with one knob changed."""
    sub = SUBJECTS[subject]
    if axis.level:  # a level's own scene, as users run it, with one knob changed
        return {"name": "convergence", "fidelity": axis.level,
                "description": f"convergence study: {axis.name} = {value} ({subject})",
                "bed": {"material": "glass-beads", "container": "pvc-bucket", "share_ratio": 1e12},
                "scene": axis.scene_at(value),
                "sweep": {"impactor": [sub["impactor"]], "v_c": sub["v_c"], "g_eff": [9.81], "seed": list(axis.seeds)},
                "run": {"max_retries": 2, "hang_timeout": 3600.0}}
    scene = dict(BASE)
    # one bed a seed for all the subject's speeds, as the study ran (its beds' identities)
    bed = {"material": "glass-beads", "container": "pvc-bucket", "youngs_modulus": BASE_MODULUS, "share_ratio": 1e12}
    if axis.name == "grains" and grain_wall is not None:
        scene["wall_factor"] = grain_wall
    if value == REAL:
        if axis.key == "wall_factor":
            bed["full_width"] = True
        else:
            scene["bottom_factor"] = 20.0  # deeper than the 25 cm fill: the real fill it is
    elif axis.key == "youngs_modulus":
        bed["youngs_modulus"] = float(value)
    else:
        scene[axis.key] = value
    return {"name": "convergence", "fidelity": "draft",
            "description": f"convergence study: {axis.name} = {value} ({subject})",
            "bed": bed, "scene": scene,
            "sweep": {"impactor": [sub["impactor"]], "v_c": sub["v_c"], "g_eff": [9.81], "seed": list(axis.seeds)},
            "run": {"max_retries": 2, "hang_timeout": 3600.0}}


def _token(value) -> str:
    """A point's value as the command line and the file names write it: 9, 4.5, 5e9."""
    return f"{float(value):g}".replace("e+0", "e").replace("e+", "e")


def cluster_spec_path(axis: str, value, subject: str) -> Path:
    """Where a point's cluster spec is written: bench/specs/convergence-<axis>-<value>[-<subject>].toml (the
    sphere's points keep their names, another subject's say whose they are; 9, 12, 5e9, 4p5)."""
    token = _token(value).replace(".", "p")
    return benchlib.ROOT / "bench" / "specs" / (f"convergence-{axis}-{token}"
                                                  + ("" if subject == "sphere" else f"-{subject}") + ".toml")


def write_cluster_spec(axis: str, value: float, subject: str, grain_wall: float) -> Path:
    """bench/specs/convergence-<axis>-<value>[-<subject>].toml: one point beyond this machine, with its plan's
    size."""
    ax = AXES[axis]
    data = point_spec(subject, ax, value, grain_wall)
    path = cluster_spec_path(axis, value, subject)
    token = _token(value)
    rows, _, _ = plan_rows(parse_spec(data, source="bench/convergence.py"), benchlib.runs_root(None), Machine.from_env())
    core_h = sum(r["core_seconds"] for r in rows) / 3600
    beds = [r for r in rows if r["kind"] == "bed"]
    name = path.stem
    header = (f"The {axis} axis of bench/convergence.py ({subject}) at {token}, beyond this machine: written by\n"
              f"`.venv/bin/python bench/convergence.py --write-spec {axis}={token} --subject {subject}` (the study's\n"
              f"point_spec, so its runs are the study's: same parameters, same case keys).  {len(beds)} bed(s) of up to\n"
              f"{max(r['grains'] for r in beds):,} grains; `campaign plan` estimates {core_h:.1f} core-hours at this\n"
              "machine's throughput (bench/results/throughput.md; the refined beds of the grain-size axis ran\n"
              "0.7-1.4x it).  For a cluster:\n"
              f"  campaign plan bench/specs/{name}.toml\n"
              + benchlib.submit_lines(parse_spec(data, source="bench/convergence.py"), f"{name}.toml") +
              "then copy the run folders into the study's runs (<runs>/convergence/) and\n"
              "`bench/convergence.py --only-report` reads them with the rest (results select runs by parameters).")
    path.write_text(spec_toml(data, header))
    return path


def points(studies, subjects, grain_wall, late: bool = True):
    """Every study point in running order: subject by subject, axis by axis, the late values last."""
    for phase in ("main", "late") if late else ("main",):
        for subject in subjects:
            for name in studies:
                ax = AXES[name]
                if subject not in ax.subjects:
                    continue
                values = ax.values_for(subject) if phase == "main" else ax.late
                for value in values:
                    yield ax, subject, value, point_spec(subject, ax, value, grain_wall)


def merged_plan(specs, version: str):
    """One plan of several specs of the same campaign (one folder): the executor then keeps every core
    busy across the points of an axis instead of idling at the end of each point."""
    beds, impacts = [], []
    for spec in specs:
        plan = make_plan(spec, version)
        offset = len(impacts)
        impacts += list(plan.impacts)
        beds += [replace(b, impacts=tuple(k + offset for k in b.impacts)) for b in plan.beds]
    return Plan(spec=specs[0], beds=tuple(beds), impacts=tuple(impacts))


COORDS = ["study", "subject", "value", "seed", "v_c"]  # what a row of convergence.csv is a measurement of


def missing_seeds(ax, subject: str, value, spec, root: Path) -> list[int]:
    """The seeds of a point not every speed of which is measured: neither done on disk (by parameters:
    ``campaign.results`` selects runs by parameters, so a point run with an older template counts; the
    templates changed since the first points only in diagnostics, not in the dynamics) nor standing in the
    committed convergence.csv (a row of an earlier session whose case is planned unchanged, see ``collect``)."""
    df = campaign.results(spec, root)
    done = {(round(float(v), 6), int(s)) for v, s in zip(df["v_c"], df["seed"])} if not df.empty else set()
    keys = benchlib.planned_case_keys(spec)
    planned = {(ax.name, subject, str(value), seed, v): k for (v, seed), k in keys.items()}
    kept = benchlib.keep_committed(pd.DataFrame(), benchlib.RESULTS / "convergence.csv", planned, COORDS, legacy=True)
    done |= {(round(float(v), 6), int(s)) for v, s in zip(kept.get("v_c", ()), kept.get("seed", ()))}
    return [s for s in spec.seeds if any((round(float(v), 6), s) not in done for v in spec.v_c)]


def run(studies, subjects, root: Path, jobs: int, grain_wall: float, rerun: bool = False,
        values: set | None = None, seeds: set | None = None) -> None:
    """Axis by axis (subject by subject), every point of an axis in one run of the executor; ``values``
    (numbers, or REAL) keeps only those points of the axes, ``seeds`` only those of a point's seeds (the
    rest for a later session: the report counts each point's seeds)."""
    machine = Machine.from_env()
    version = machine.version()
    groups: dict[tuple, list] = {}
    for ax, subject, value, data in points(studies, subjects, grain_wall):
        if values is not None and (value if value == REAL else float(value)) not in values:
            continue
        late = value in ax.late
        spec = parse_spec(data, source="bench/convergence.py")
        unmeasured = spec.seeds if rerun else missing_seeds(ax, subject, value, spec, root)
        missing = [m for m in unmeasured if seeds is None or m in seeds]
        later = sorted(set(unmeasured) - set(missing))  # not measured, not asked for now (--seeds)
        if not missing:
            print(f"[{ax.name} {subject}] {value}: measured already"
                  + (f" but seeds {later}, left for later" if later else ""), flush=True)
            continue
        if len(missing) < len(spec.seeds):  # a seed added to an axis runs alone, the others stand
            measured = sorted(set(spec.seeds) - set(unmeasured))
            print(f"[{ax.name} {subject}] {value}: running seeds {missing}"
                  + (f"; measured already {measured}" if measured else "")
                  + (f"; left for later {later}" if later else ""), flush=True)
            spec = parse_spec({**data, "sweep": {**data["sweep"], "seed": list(missing)}}, source="bench/convergence.py")
        groups.setdefault((late, subject, ax.name), []).append(spec)
    for (late, subject, axis), specs in groups.items():
        t0 = time.time()
        tag = f"[{axis} {subject}]"
        print(f"{tag} start: {len(specs)} points", flush=True)
        s = run_plan(merged_plan(specs, version), version, root, machine, jobs=jobs, wait_lock=True,
                     log=lambda m: print(f"{tag} {m}", flush=True))
        print(f"{tag} {time.time() - t0:.0f} s, {len(s['attempted'])} run(s) attempted", flush=True)


# ------------------------------------------------------------------ collect

def collect(studies, subjects, root: Path, grain_wall: float) -> pd.DataFrame:
    prov = benchlib.provenance()
    rows = []
    planned = {}  # (study, subject, value, seed, v_c) -> case_key
    for ax, subject, value, data in points(studies, subjects, grain_wall):
        spec = parse_spec(data, source="bench/convergence.py")
        keys = benchlib.planned_case_keys(spec)
        planned.update({(ax.name, subject, str(value), seed, v): k for (v, seed), k in keys.items()})
        df = campaign.results(spec, root)
        if df.empty:
            continue
        cdir = root / spec.name
        for _, r in df.iterrows():
            imp = benchlib.cost_of(cdir / r["run"])
            bed_dir = cdir / _bed_of(cdir / r["run"])
            bed = benchlib.cost_of(bed_dir)
            n_share = max(1, len(SUBJECTS[subject]["v_c"]))
            rows.append({"study": ax.name, "subject": subject, "value": str(value), "x": _x(ax, value, r),
                         "seed": int(r["seed"]), "v_c": r["v_c"], "run": r["run"], "n_grains": r["n_grains"],
                         "bed_radius": r["bed_radius"], "timestep": r["timestep"],
                         **{q: r[q] for q in QUANTITIES}, "flags": r["flags"] if isinstance(r["flags"], str) else "",
                         "impact_core_s": imp["core_seconds"], "bed_core_s": bed["core_seconds"],
                         "bed_at_floor": _bed_at_floor(bed_dir),
                         "core_s": imp["core_seconds"] + bed["core_seconds"] / n_share,
                         "case_key": keys.get((round(float(r["v_c"]), 6), int(r["seed"]))), **prov})
    # what earlier sessions measured and committed, for the points whose runs are not on this disk
    # (legacy: rows of 2026-12-15 and before carry no case_key; the points have not changed since)
    return benchlib.keep_committed(pd.DataFrame(rows), benchlib.RESULTS / "convergence.csv", planned, COORDS,
                                   legacy=True)


def _bed_of(run_dir: Path) -> str:
    return read_meta(run_dir)["params"]["bed_dir"]


def _bed_at_floor(bed_dir: Path) -> bool:
    """Whether a done bed settled at its rolling model's floor (bed.json, ``kinds.bed.how_settled``), not by its
    threshold."""
    return bool(read_json(bed_dir / "bed.json").get("settled_at_floor", False))


def _sizing_of_subject_r(R: float) -> dict:
    subject = next(k for k, v in SUBJECTS.items() if math.isclose(v["R"], R, rel_tol=1e-3))
    scenes = _sizing(subject)
    return {"d_max": max(s.d_max for s in scenes.values()), "d_pred": max(s.predicted_depth for s in scenes.values())}


def _x(ax: Axis, value, row) -> float:
    """A number for the axis value (the real wall and fill as their multiple of R)."""
    if value != REAL:
        return float(value)

    R = row["R"]
    base = _sizing_of_subject_r(R)
    if ax.key == "wall_factor":
        return (row["bed_radius"] - base["d_max"]) / R  # the bucket's wall, as value x R + d_max
    return (CONTAINERS["pvc-bucket"].fill_depth - base["d_pred"]) / R  # the fill below the deepest predicted d


# ------------------------------------------------------------------ analysis

def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Mean, standard deviation and standard error over seeds, per study, subject, value, v_c."""
    out = []
    for key, g in df.groupby(["study", "subject", "value", "v_c"], sort=False):
        row = dict(zip(["study", "subject", "value", "v_c"], key))
        row["x"] = float(g["x"].iloc[0])
        row["n"] = len(g)
        row["core_s"] = float(g["core_s"].median())
        row["n_grains"] = int(g["n_grains"].median())
        beds = g.drop_duplicates("seed")["bed_core_s"]  # one bed a seed, shared by its speeds (NaN: none known)
        row["bed_core_s_min"], row["bed_core_s_max"] = float(beds.min()), float(beds.max())
        row["flags"] = ",".join(sorted({f for fl in g["flags"] for f in str(fl).split(",") if f and f != "nan"}))
        floor = g.drop_duplicates("seed")["bed_at_floor"] if "bed_at_floor" in g else pd.Series(dtype=object)
        # beds settled at the floor (True, or "True" read back from the CSV; rows from before the column: none)
        row["n_floor"] = int(sum(str(v).lower() == "true" for v in floor))
        for q in QUANTITIES:
            v = g[q].to_numpy(float)
            row[f"{q}_mean"] = float(np.nanmean(v))
            row[f"{q}_sd"] = float(np.nanstd(v, ddof=1)) if np.isfinite(v).sum() > 1 else math.nan
            row[f"{q}_se"] = row[f"{q}_sd"] / math.sqrt(np.isfinite(v).sum()) if np.isfinite(v).sum() > 1 else math.nan
        out.append(row)
    return with_floor_bound(pd.DataFrame(out))


FLOOR_AXIS = "settle"  # the axis that measured what a bed settled ten times higher does to the quantities
FLOOR_QUANTITIES = ("d", "t_c")


def floor_bias(summ: pd.DataFrame) -> dict[tuple[float, str], float]:
    """{(v_c, quantity): relative bound} of what settling at the floor may do to a sphere's quantity.  A bed at the
    floor is settled once every zone is below ``settle_floor`` (FINE_FLOOR: 10) x its threshold, so it may hold up to
    10x the threshold's kinetic energy where a bed settled by its threshold holds at most 1x: the settle axis
    measured the same factor, 1e-5 against 1e-6 m g d (the draft's grains, three seeds), and the bound is what it
    measured, |q(1e-5) / q(1e-6) - 1|, or the scatter of that change where the change is smaller (a difference
    within the scatter is no difference, but no smaller bound either).  Empty without the settle axis' two points."""
    factor = dict(FINE_FLOOR)["settle_floor"]
    s = summ[(summ.study == FLOOR_AXIS) & (summ.subject == "sphere")] if len(summ) else summ
    out = {}
    for v_c, g in (s.groupby("v_c") if len(s) else ()):
        lo = g[np.isclose(g.x, g.x.min())]
        hi = g[np.isclose(g.x, g.x.min() * factor)]
        if lo.empty or hi.empty:
            continue
        lo, hi = lo.iloc[0], hi.iloc[0]
        for q in FLOOR_QUANTITIES:
            change = hi[f"{q}_mean"] / lo[f"{q}_mean"] - 1
            scatter = abs(hi[f"{q}_mean"] / lo[f"{q}_mean"]) * math.hypot(_rel(hi[f"{q}_se"], hi[f"{q}_mean"]),
                                                                          _rel(lo[f"{q}_se"], lo[f"{q}_mean"]))
            out[(round(float(v_c), 6), q)] = max(abs(float(change)), float(np.nan_to_num(scatter)))
    return out


# What a second coarser zone (refine_steps one more than its axis') may do to a quantity: refinement.md's reduced-rd6, the
# graded bed settled in place (as they run) against the one-step refinement (study, variant, reference, in refinement_diffs.csv); where that
# reference is not yet measured, against the homogeneous quarter (both steps together: no smaller bound).
GRADING_DIFFS = (("reduced-rd6", "quarter-refined-narrow-2-in-place", "quarter-refined-narrow"),
                 ("reduced-rd6", "quarter-refined-narrow-2-in-place", "quarter"))


def grading_bias(path: Path | None = None) -> dict[tuple[float, str], float]:
    """{(v_c, quantity): relative bound} of what a second coarser zone does: the measured difference of the graded bed from
    its reference, or its standard error where the difference is smaller (``floor_bias``' rule), from the first of
    GRADING_DIFFS measured at that speed with several seeds on both sides.  Empty while none is."""
    path = benchlib.RESULTS / "refinement_diffs.csv" if path is None else path
    try:
        diffs = pd.read_csv(path)
    except FileNotFoundError:
        return {}
    out = {}
    for study, variant, reference in reversed(GRADING_DIFFS):  # the first listed wins
        g = diffs[(diffs.study == study) & (diffs.variant == variant) & (diffs.reference == reference)]
        for r in g.itertuples():
            # a difference of exactly zero is the same bed run twice (a bed with no room for the extra zone: at
            # R/d 6 the 1 m/s bed), no measurement of the grading (refinement.compare leaves such runs out; a CSV
            # written before it did may hold them)
            if np.isfinite(r.diff) and np.isfinite(r.se) and r.diff != 0.0:
                out[(round(float(r.v_c), 6), r.quantity)] = max(abs(float(r.diff)), float(r.se))
    return out


def _graded(study: str, x: float) -> bool:
    """Whether a point's bed grades beyond its axis' own refinement (its point_scene's refine_steps)."""
    ax = AXES.get(study)
    if ax is None or not ax.level:
        return False
    point = dict(dict(ax.point_scene).get(x, ()))
    return point.get("refine_steps", 0) > dict(ax.scene).get("refine_steps", 0)


def fit_se(s: pd.DataFrame, q: str) -> pd.Series:
    """What an extrapolation draws each point within: its standard error and the floor's and the grading's bounds
    (``with_floor_bound``), or its standard error alone in a summary made without them."""
    return s[f"{q}_se_all"] if f"{q}_se_all" in s else s[f"{q}_se"]


def with_floor_bound(summ: pd.DataFrame, grading: dict | None = None) -> pd.DataFrame:
    """The summary with ``{q}_floor`` (the floor's bound on a point some of whose beds settled at the floor,
    ``floor_bias`` x its mean; 0 elsewhere), ``{q}_grading`` (the second coarser zone's bound on a point whose bed
    grades beyond its axis' refinement, ``grading_bias`` x its mean, or ``grading`` given; NaN while not measured
    at its speed; 0 elsewhere) and ``{q}_se_all`` (its standard error and those bounds in quadrature: what an
    extrapolation draws the point within; NaN where a bound is unknown).  A point at the floor at a speed the settle
    axis did not measure is an error: its bound is unknown."""
    if summ.empty:
        return summ
    bias = floor_bias(summ)
    grading = grading_bias() if grading is None else grading
    graded = np.array([_graded(st, float(x)) for st, x in zip(summ["study"], summ["x"])])
    summ = summ.copy()
    at_floor = summ["n_floor"].fillna(0).to_numpy() > 0
    unknown = sorted({float(v) for v, f in zip(summ["v_c"], at_floor) if f
                      and any((round(float(v), 6), q) not in bias for q in FLOOR_QUANTITIES)})
    if unknown:
        raise ValueError(f"beds settled at the floor at v_c {unknown} m/s, where the {FLOOR_AXIS} axis measured no "
                         f"bound (it has {sorted({v for v, _ in bias})})")
    for q in (q for q in QUANTITIES if f"{q}_mean" in summ):
        b = np.array([bias.get((round(float(v), 6), q), 0.0) for v in summ["v_c"]])
        summ[f"{q}_floor"] = np.where(at_floor, b * summ[f"{q}_mean"].abs(), 0.0)
        gb = np.array([grading.get((round(float(v), 6), q), math.nan) for v in summ["v_c"]])
        summ[f"{q}_grading"] = np.where(graded, gb * summ[f"{q}_mean"].abs(), 0.0)
        summ[f"{q}_se_all"] = np.sqrt(np.nan_to_num(summ[f"{q}_se"].to_numpy(float), nan=0.0) ** 2
                                      + summ[f"{q}_floor"] ** 2 + summ[f"{q}_grading"] ** 2)
        summ.loc[summ[f"{q}_se"].isna() & ~at_floor & ~graded, f"{q}_se_all"] = math.nan
    return summ


def _h(ax: Axis, x: float) -> float:
    return 1.0 / x if ax.resolution == "inverse" else x


def extrapolate(ax: Axis, xs, ys) -> dict | None:
    """q(h) = q_inf + A h^p through three or more points (h -> 0 converged), by least squares over p."""
    if ax.resolution == "none" or len(xs) < 3:
        return None
    h = np.array([_h(ax, x) for x in xs])
    y = np.array(ys, float)
    if not np.all(np.isfinite(y)):
        return None
    best = None
    for p in np.linspace(*P_RANGE, 76):
        A = np.column_stack([np.ones_like(h), h**p])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        res = float(np.sum((A @ coef - y) ** 2))
        if best is None or res < best[0]:
            best = (res, p, coef)
    _, p, (q_inf, a) = best
    if p <= P_RANGE[0] + 1e-9 or p >= P_RANGE[1] - 1e-9:
        return None  # the best exponent sits at the search's bound: no power law through these points
    return {"q_inf": float(q_inf), "a": float(a), "p": float(p), "h_last": float(h.min()), "h_first": float(h.max())}


REAL_R_OVER_D = 0.0191 / 0.000335  # Fig. 2's sphere over the paper's mean bead diameter (Table I: 0.25-0.42 mm)
EXTRAPOLATION_DRAWS = 2000  # Monte Carlo draws of the points within their standard errors


def extrapolate_to(ax: Axis, xs, ys, ses, x_at: float, draws: int = EXTRAPOLATION_DRAWS, seed: int = 1) -> dict | None:
    """The power law q = q_inf + A h^p (``extrapolate``: p by least squares within P_RANGE) through three or more
    points, read at ``x_at`` (e.g. the real beads' R/d) and at h -> 0, with its uncertainty: the same fit through
    ``draws`` sets of points drawn within their standard errors (normal), the spread (16-84 %) of what those fits
    give, and the share of draws whose best p sits at a bound of P_RANGE (no power law through them: left out of
    the spread, and said).  None with fewer than three points or no fit through the means."""
    best = extrapolate(ax, xs, ys)
    if best is None:
        return None
    h_at = _h(ax, x_at)

    def value(fit):
        return fit["q_inf"] + (fit["a"] * h_at ** fit["p"] if fit.get("a") is not None else 0.0)

    rng = np.random.default_rng(seed)
    ys, ses = np.asarray(ys, float), np.nan_to_num(np.asarray(ses, float), nan=0.0)
    at_x, at_inf, bounded = [], [], 0
    for _ in range(draws):
        fit = extrapolate(ax, xs, ys + rng.normal(0.0, 1.0, len(ys)) * ses)
        if fit is None:
            bounded += 1
            continue
        at_x.append(value(fit))
        at_inf.append(fit["q_inf"])
    lo, hi = (np.percentile(at_x, [16, 84]) if at_x else (math.nan, math.nan))
    lo_inf, hi_inf = (np.percentile(at_inf, [16, 84]) if at_inf else (math.nan, math.nan))
    return {**best, "x_at": x_at, "q_at": value(best), "q_at_lo": float(lo), "q_at_hi": float(hi),
            "q_inf_lo": float(lo_inf), "q_inf_hi": float(hi_inf), "bounded_share": bounded / draws}


def by_fineness(ax: Axis, s: pd.DataFrame) -> pd.DataFrame:
    """The points from the coarsest to the finest: a "direct" axis (a step, a threshold) is finer as its
    value falls, the others as it grows."""
    return s.sort_values("x", ascending=ax.resolution != "direct")


def verdict(ax: Axis, s: pd.DataFrame, q: str) -> dict:
    """Converged (the last two points agree within their scatter) or the trend, per subject and v_c.  A point of
    one seed has no scatter to agree within: it is left out while two points with scatter remain."""
    if "n" in s.columns and (s["n"] < 2).any() and (s["n"] >= 2).sum() >= 2:
        s = s[s["n"] >= 2]
    s = by_fineness(ax, s)
    vals, ses = s[f"{q}_mean"].to_numpy(), s[f"{q}_se"].to_numpy()
    last, prev = vals[-1], vals[-2] if len(vals) > 1 else math.nan
    se = math.hypot(ses[-1] if np.isfinite(ses[-1]) else 0.0, ses[-2] if len(ses) > 1 and np.isfinite(ses[-2]) else 0.0)
    change = (last - prev) / abs(last) if last else math.nan
    first_change = (last - vals[0]) / abs(last) if last else math.nan
    converged = bool(np.isfinite(change) and abs(last - prev) <= max(2 * se, 0.0) and se > 0)
    ex = extrapolate(ax, s["x"].tolist(), vals.tolist())
    return {"last": last, "change_last": change, "change_total": first_change, "se_pair": se,
            "converged": converged, "extrapolation": ex}


def converged_value(ax: Axis, s: pd.DataFrame, q: str) -> tuple[float, float, str]:
    """(value, standard error, how it was had) of a quantity converged along one axis: the last point
    where the last two agree, else the extrapolation where three points give one, else the last point."""
    s = by_fineness(ax, s)
    vd = verdict(ax, s, q)
    last = s.iloc[-1]
    if vd["converged"] or len(s) < 3:
        return float(last[f"{q}_mean"]), float(last[f"{q}_se"]), "converged" if vd["converged"] else "last point"
    if vd["extrapolation"]:
        return vd["extrapolation"]["q_inf"], float(last[f"{q}_se"]), "extrapolated"
    return float(last[f"{q}_mean"]), float(last[f"{q}_se"]), "last point (not converged)"


def budget(summ: pd.DataFrame) -> pd.DataFrame:
    """What each reduction of the draft scene costs: its error against the value converged along its axis."""
    rows = []
    for (name, subject, v_c), s in summ.groupby(["study", "subject", "v_c"]):
        ax = AXES[name]
        base = s[np.isclose(s.x, _base_x(ax, subject))]
        if base.empty or len(s) < 2:
            continue
        b = base.iloc[0]
        for q in QUANTITIES:
            conv, conv_se, how = converged_value(ax, s, q)
            err = b[f"{q}_mean"] / conv - 1 if conv else math.nan
            se = abs(b[f"{q}_mean"] / conv) * math.hypot(_rel(b[f"{q}_se"], b[f"{q}_mean"]), _rel(conv_se, conv))
            rows.append({"study": name, "subject": subject, "v_c": v_c, "quantity": q, "draft": b[f"{q}_mean"],
                         "converged": conv, "converged_se": conv_se, "how": how, "error": err, "error_se": se,
                         "change_last": verdict(ax, s, q)["change_last"]})
    return pd.DataFrame(rows)


def _rel(se, v) -> float:
    return float(se / v) if np.isfinite(se) and v else 0.0


def _base_x(ax: Axis, subject: str) -> float:
    if ax.level:
        return float(getattr(FIDELITY[ax.level], ax.key))
    base = {"youngs_modulus": BASE_MODULUS}.get(ax.key, BASE.get(ax.key))
    return float(base)


def summed(name: str, level: str | None = None) -> bool:
    """Whether an axis' error enters a sum of the budget of ``level`` (None: the study's base scene): one axis per
    knob, the one varied from that level where there is one (grains-standard for the standard level's grain size),
    else the one varied from the base (a knob measured twice is counted once)."""
    ax = AXES[name]
    if ax.level:
        return ax.level == level
    return not any(o.key == ax.key and o.level and o.level == level for o in AXES.values())


def _by_subject(frame: pd.DataFrame):
    """(subject, its rows, its studies in running order) for each subject with rows."""
    for subject in SUBJECTS:
        sb = frame[frame.subject == subject]
        if not sb.empty:
            yield subject, sb, [s for s in ORDER if s in set(sb.study)]


def budget_md(b: pd.DataFrame) -> list[str]:
    if b.empty:
        return []
    lines = ["## The error budget of the study's base scene (the draft level as it was)\n",
             "The base is the draft level before this study changed it (a 3 R wall, 5e7 Pa); the draft level "
             "now sizes its wall from the predicted depth (0.6 d_pred) and simulates 2e8 Pa, which the radius "
             "and modulus columns below price. "
             "Each reduction's error: the draft value against the value converged along that axis alone "
             "(converged: the last points agree; extrapolated: q_inf of the power law; else the last point), "
             "+/- its standard error from the seeds. 'all': the product of the (1 + error) of the axes (a knob "
             "measured on two axes counted once, on the one varied from this base: grains, not grains-standard), the "
             "combined error if the reductions are independent (each level's, measured against the reference "
             "scene, is the next section's and bench/results/ladder.md's).\n"]

    def error(r):
        return f"{100 * r.error:+.1f} +/- {100 * r.error_se:.1f} %" if np.isfinite(r.error) else None

    def combined(rows):
        return f"{100 * (float(np.prod([1 + r.error for r in rows])) - 1):+.1f} %"

    return lines + _axes_table(b, error, combined)


def converged_md(b: pd.DataFrame) -> list[str]:
    """Each quantity's value converged along each axis (or, where it is not, the last point and its trend):
    the study's answer, axis by axis, in the quantities' units."""
    if b.empty:
        return []
    lines = ["## The converged value of each quantity, axis by axis\n",
             "Per axis alone: the value where its last two points agree (c), the power law's q_inf through three "
             "points (x), or, not converged in reach, the finest point measured and the change its last step made "
             "(the trend: more of the axis moves the value that way), +/- the seeds' standard error. The error "
             "each costs the base scene is the next section's.\n"]
    marks = {"converged": "c", "extrapolated": "x"}

    def value(r):
        if not np.isfinite(r.converged):
            return None
        se = f" +/- {fmt(r.quantity, r.converged_se).split()[0]}" if np.isfinite(r.converged_se) else ""
        return f"{fmt(r.quantity, r.converged)}{se} ({marks.get(r.how) or f'trend {100 * r.change_last:+.0f} % a step'})"

    return lines + _axes_table(b, value)


def _axes_table(b: pd.DataFrame, cell, total=None) -> list[str]:
    """The budget's rows as tables, one a subject: a row per speed and quantity, a column per axis; ``cell``
    renders one axis' row (None: '-'), ``total`` (if given) a last column from the rows rendered."""
    lines = []
    for subject, sb, studies in _by_subject(b):
        lines += [f"**{subject}**\n", "| v_c | quantity | " + " | ".join(studies) + (" | all |" if total else " |"),
                  "|" + "---|" * (len(studies) + 2 + (total is not None))]
        for v_c in sorted(set(sb.v_c)):
            for q in QUANTITIES:
                found = [sb[(sb.study == st) & (sb.v_c == v_c) & (sb.quantity == q)] for st in studies]
                rendered = [(f.iloc[0], cell(f.iloc[0])) if not f.empty else (None, None) for f in found]
                cells = [c or "-" for _, c in rendered]
                last = f" | {total([r for r, c in rendered if c and summed(r.study)])}" if total else ""
                lines.append(f"| {v_c:g} | {q} | " + " | ".join(cells) + last + " |")
        lines.append("")
    return lines


LEVELS = ("tiny", "draft", "standard", "fine")


@functools.lru_cache(maxsize=None)
def _sizing(subject: str, level: str | None = None):
    """{v_c: scene} of the subject's speeds: at a level as users run it (its beds shared by its rule), or
    (level None) in the study's base scene."""
    if level is None:
        data = point_spec(subject, AXES["radius"], BASE["wall_factor"])
    else:
        data = {"name": "levels", "fidelity": level, "bed": {"material": "glass-beads", "container": "pvc-bucket"},
                "sweep": {"impactor": [SUBJECTS[subject]["impactor"]], "v_c": SUBJECTS[subject]["v_c"], "g_eff": [9.81]}}
    return {i.case.v_c: i.scene for i in make_plan(parse_spec(data, source="bench/convergence.py"), "unknown").impacts}


def level_x(level: str, ax: Axis, subject: str, v_c: float) -> float:
    """Where a fidelity level's case at v_c sits on an axis, in the axis' own unit: the radius as
    (bed radius - d_max) / R, the depth as (bed depth - the deepest predicted d of the subject) / R, both
    of the bed the case is run in at that level (shared beds are sized for their deepest member)."""
    fid = FIDELITY[level]
    R = SUBJECTS[subject]["R"]
    sc = _sizing(subject, level)[v_c]
    if ax.key == "wall_factor":
        return (sc.bed_radius - sc.d_max) / R
    if ax.key == "bottom_factor":
        return (sc.bed_depth - max(s.predicted_depth for s in _sizing(subject).values())) / R
    if ax.key == "youngs_modulus":
        return float(fid.youngs_modulus or BASE_MODULUS)
    return float(getattr(fid, ax.key))


def at(ax: Axis, s: pd.DataFrame, q: str, x: float) -> tuple[float, float] | None:
    """The study's value of q at x: a measured point, or linear in h between the two that bracket it;
    None outside the measured range (no extrapolation of a level's error)."""
    pts = sorted(((_h(ax, float(r.x)), float(r[f"{q}_mean"]), float(r[f"{q}_se"])) for _, r in s.iterrows()))
    h = _h(ax, x)
    for hi, m, se in pts:
        if math.isclose(hi, h, rel_tol=1e-6):
            return m, se
    for (h0, m0, s0), (h1, m1, s1) in zip(pts, pts[1:]):
        if h0 < h < h1:
            w = (h - h0) / (h1 - h0)
            return m0 + w * (m1 - m0), math.hypot((1 - w) * (s0 if np.isfinite(s0) else 0.0), w * (s1 if np.isfinite(s1) else 0.0))
    return None


def level_budget(summ: pd.DataFrame) -> pd.DataFrame:
    """Each level's error on each axis: the study at the level's value against the axis' converged value.
    The axes were varied from the old draft base, so each is a reduction's cost there, summed as if
    independent; the ladder (bench/results/ladder.csv) measures the combination."""
    rows = []
    for (name, subject, v_c), s in summ.groupby(["study", "subject", "v_c"]):
        ax = AXES[name]
        if len(s) < 2:
            continue
        for level in LEVELS:
            x = level_x(level, ax, subject, v_c)
            for q in QUANTITIES:
                conv, conv_se, how = converged_value(ax, s, q)
                got = at(ax, s, q, x)
                err = got[0] / conv - 1 if got and conv else math.nan
                se = (abs(got[0] / conv) * math.hypot(_rel(got[1], got[0]), _rel(conv_se, conv))
                      if got and conv else math.nan)
                rows.append({"level": level, "study": name, "subject": subject, "v_c": v_c, "quantity": q,
                             "x": x, "error": err, "error_se": se, "converged": conv, "how": how})
    return pd.DataFrame(rows)


def level_budget_md(lb: pd.DataFrame, ladder_csv: Path) -> list[str]:
    if lb.empty:
        return []
    measured = pd.read_csv(ladder_csv) if ladder_csv.exists() else pd.DataFrame()
    if measured.empty or not {"level", "v_c", "err_d"} <= set(measured.columns) or "reference" not in set(measured.level):
        measured = pd.DataFrame()  # not (yet) a ladder against the converged reference
    lines = ["## Each level's budget: where it sits on each axis, and what that costs\n",
             "Per level, the value it uses on each axis at each speed (the radius and the depth of the bed the "
             "case runs in, shared beds being sized for their deepest member, in the axes' units; the "
             "modulus in Pa) and the error that value costs there against the axis' converged value, read from the "
             "study (a measured point, or linear in h between two; '-' where the level lies outside the measured "
             "range: no extrapolation). 'sum' adds the axes' errors (independent reductions; a knob measured on two "
             "axes counted once, on the one varied from the level where there is one, the others marked 'not "
             "summed'); 'measured' is the "
             "level against the converged reference scene in one combined run (bench/results/ladder.md), where "
             "the ladder has run it.\n"]
    for subject, sb, studies in _by_subject(lb):
        def values(lv, st):  # the level's value on an axis, per speed where it differs
            xs = sb[(sb.level == lv) & (sb.study == st) & (sb.quantity == QUANTITIES[0])].sort_values("v_c").x
            xs = [round(float(x), 6) for x in xs]
            return f"{xs[0]:.3g}" if len(set(xs)) == 1 else "/".join(f"{x:.3g}" for x in xs)

        lines.append(f"**{subject}**: the levels' values (per speed, {'/'.join(f'{v:g}' for v in SUBJECTS[subject]['v_c'])} "
                     "m/s, where they differ; in the axes' units): " + "; ".join(
                         f"{lv} " + ", ".join(f"{st} {values(lv, st)}" for st in studies) for lv in LEVELS) + "\n")
        lines += ["| level | v_c | quantity | " + " | ".join(studies) + " | sum | measured |",
                  "|" + "---|" * (len(studies) + 5)]
        for lv in LEVELS:
            for v_c in sorted(set(sb.v_c)):
                for q in QUANTITIES:
                    cells, total, known = [], 0.0, True
                    for st in studies:
                        r = sb[(sb.level == lv) & (sb.study == st) & (sb.v_c == v_c) & (sb.quantity == q)]
                        if r.empty or not np.isfinite(r.iloc[0].error):
                            cells.append("-")
                            known = known and not summed(st, lv)
                            continue
                        if summed(st, lv):
                            total += r.iloc[0].error
                        cells.append(f"{100 * r.iloc[0].error:+.1f} +/- {100 * r.iloc[0].error_se:.1f} %"
                                     + ("" if summed(st, lv) else " (not summed)"))
                    m = (measured[(measured.level == lv) & np.isclose(measured.v_c, v_c)]
                         if subject == "sphere" and not measured.empty else pd.DataFrame())
                    meas = "-"
                    if not m.empty and np.isfinite(m.iloc[0][f"err_{q}"]):
                        e, se = m.iloc[0][f"err_{q}"], m.iloc[0][f"err_{q}_se"]
                        meas = f"{100 * e:+.1f} " + (f"+/- {100 * se:.1f} %" if np.isfinite(se) else "% (one seed)")
                    lines.append(f"| {lv} | {v_c:g} | {q} | " + " | ".join(cells) +
                                 f" | {100 * total:+.1f} %{'' if known else ' (partial)'} | {meas} |")
        lines.append("")
    return lines


def fmt(q: str, v: float) -> str:
    if not np.isfinite(v):
        return "-"
    if q == "d":
        return f"{100 * v:.2f} cm"
    if q == "t_c":
        return f"{1000 * v:.1f} ms"
    return f"{v:.3g} m/s^2"


def missing_md(summ: pd.DataFrame, grain_wall: float | None) -> list[str]:
    """The study's points that no row measures yet, with what each would cost here (the plan's estimate) and
    the command that runs it: what `covers every axis` still lacks, said rather than left out."""
    # seeds measured at a point: the fewest over its speeds (a point measured at every seed is left out)
    have = summ.groupby(["study", "subject", summ["value"].astype(str)])["n"].min().to_dict() if len(summ) else {}
    rows, seen, total = [], set(), 0.0
    for ax, subject, value, data in points(list(ORDER), list(SUBJECTS), grain_wall):
        n_have = int(have.get((ax.name, subject, str(value)), 0))
        if n_have >= len(ax.seeds):
            continue
        spec = parse_spec(data, source="bench/convergence.py")
        key = tuple(sorted(benchlib.planned_case_keys(spec).values()))
        shared = key in seen  # the base point of several axes: one set of runs
        seen.add(key)
        core_h, grains = benchlib.plan_core_hours(spec)
        core_h *= (len(spec.seeds) - n_have) / len(spec.seeds)
        total += 0.0 if shared else core_h
        late = " (a late point)" if value in ax.late else ""
        seeds = f"{len(spec.seeds)} ({n_have} measured)" if n_have else f"{len(spec.seeds)}"
        cluster = cluster_spec_path(ax.name, value, subject) if value != REAL else None
        cluster = f"`{cluster.relative_to(benchlib.ROOT)}`" if cluster is not None and cluster.exists() else ""
        rows.append(f"| {subject} | {ax.name} | {value}{late} | {seeds} | {grains:,} | "
                    + ("(the same runs as above)" if shared else f"{core_h:.1f}") + f" | {cluster} |")
    if not rows:
        return []
    return ["## Not measured yet\n",
            "Points of the study no row measures, or not at all its seeds (the cost of what is missing by `campaign "
            "plan`'s cost model on this machine; "
            "run a subject's axis with `.venv/bin/python bench/convergence.py --run --subject S --study AXIS "
            "[--values V] [--seeds 1,2]`, or write a point for a cluster with `--write-spec AXIS=VALUE`):\n",
            "| subject | axis | value | seeds | grains (largest bed) | core-hours | cluster spec |",
            "|---|---|---|---|---|---|---|",
            *rows, f"\nIn all {total:.0f} core-hours by the plan, ~{total / 2:.0f} hours on this machine's 2 cores (the "
            "grain sizes beyond 6 and the late moduli are cluster points, their specs written and committed, ready "
            "to submit).\n"]


# A point's replicate beds do nearly the same work: they settle within 1.04-1.15x of each other's steps (the disk's
# 9 R beds in 29.5k / 31.8k steps, its real fills 53.4k / 54.5k, its 0.05 step's 142k / 142k), so their costs
# differ by more than this only where the machine was shared while they ran, or a bed ran on 2 MPI ranks alone.
LOAD_RATIO = 1.5


def cost_cell(summ: pd.DataFrame) -> str:
    """A point's cost per case (the median over its speeds' rows of ``summarise``) and its grains; where its replicate
    beds' costs differ by more than LOAD_RATIO, says so with their range: the median was measured under load, or on
    more MPI ranks than one (a bed that runs alone takes 2 ranks, which cost more core-seconds for the same work)."""
    text = f"{summ['core_s'].median():.0f} core-s, {int(summ['n_grains'].median())} grains"
    lo, hi = summ["bed_core_s_min"].min(), summ["bed_core_s_max"].max()
    if lo > 0 and hi / lo > LOAD_RATIO:
        text += (f" (its beds took {lo:.0f} to {hi:.0f} core-s, {hi / lo:.1f}x: "
                 "measured under load or across MPI ranks, the least is nearest one rank's own cost)")
    return text


def report(df: pd.DataFrame, path_md: Path, path_png: Path, grain_wall: float | None = 4.5) -> str:
    summ = summarise(df)
    lines = [benchlib.header("Convergence, one reduction at a time"),
             "Each axis varied alone from the draft scene (R/d 4.5, wall 3 R, bottom 2 R, dt 0.25 T_min, "
             "settle 1e-4 m g d, 3 size bins, mesh level 3, E = 5e7 Pa). Values: mean +/- standard error over the "
             "replicate beds (seeds); 'change' is the last point against the one before it, 'total' the last "
             "against the first (the draft value); converged = the last two points agree within twice their "
             "combined standard error. Extrapolation: q = q_inf + A h^p through the points (h = 1/value or "
             "value, -> 0 converged), p fitted; a guide, not a measurement, and said only where three points "
             "exist.\n", benchlib.rows_made_by(df)]
    for name in ORDER:
        if name not in set(summ.study):
            continue
        ax = AXES[name]
        lines.append(f"## {name}: {ax.note or ax.key}\n")
        for subject in SUBJECTS:
            s = summ[(summ.study == name) & (summ.subject == subject)]
            if s.empty:
                continue
            vals = list(dict.fromkeys(by_fineness(ax, s)["value"]))  # coarsest first, whatever the rows' order
            lines.append(f"**{subject}** ({SUBJECTS[subject]['impactor']})\n")
            head = "| v_c | quantity | " + " | ".join(f"{v} {ax.unit if v != REAL else ''}".strip() for v in vals) \
                   + " | change | total | verdict |"
            lines += [head, "|" + "---|" * (len(vals) + 5)]
            for v_c in sorted(set(s.v_c)):
                sv = s[s.v_c == v_c]
                for q in QUANTITIES:
                    cells = []
                    for v in vals:
                        r = sv[sv.value == v]
                        if r.empty:
                            cells.append("-")
                            continue
                        r = r.iloc[0]
                        se = r[f"{q}_se"]
                        cells.append(fmt(q, r[f"{q}_mean"]) + (f" +/- {fmt(q, se).split()[0]}" if np.isfinite(se) else "")
                                     + (f" (n={r['n']})" if r["n"] != len(ax.seeds) else ""))
                    if len(sv) < 2:
                        lines.append(f"| {v_c:g} | {q} | " + " | ".join(cells) + " | - | - | one point |")
                        continue
                    vd = verdict(ax, sv, q)
                    word = "converged" if vd["converged"] else "not converged"
                    if vd["extrapolation"]:
                        e = vd["extrapolation"]
                        word += f"; extrapolated {fmt(q, e['q_inf'])} (p = {e['p']:.2g})"
                    lone = [v for v in vals if ((sv.value == v) & (sv.n < 2)).any()]
                    if lone and (sv.n >= 2).sum() >= 2:
                        word += f" (without {', '.join(map(str, lone))}: one seed, no scatter yet)"
                    lines.append(f"| {v_c:g} | {q} | " + " | ".join(cells) +
                                 f" | {100 * vd['change_last']:+.1f} % | {100 * vd['change_total']:+.1f} % | {word} |")
            cost = " | ".join(f"{v}: {cost_cell(s[s.value == v])}" for v in vals)
            flags = "; ".join(f"{v}: {','.join(sorted(set(','.join(s[s.value == v]['flags']).split(',')) - {''})) or 'none'}"
                              for v in vals)
            lines.append(f"\nCost per case (impact + its share of the bed): {cost}.\nFlags: {flags}.\n")
    lines += real_beads_md(summ)
    lines += held_out_md(held_out(summ))
    lines += reductions_md(path_md.with_name("refinement_diffs.csv"))
    truth = grain_truths(summ)
    gl = grain_level(summ, truth=truth)
    lines += grain_level_md(gl, summ, truth)
    gl.to_csv(path_md.with_name("convergence_grain_level.csv"), index=False)
    lines += missing_md(summ, grain_wall)
    b = budget(summ)
    lines += converged_md(b)
    lines += budget_md(b)
    b.to_csv(path_md.with_name("convergence_budget.csv"), index=False)
    lb = level_budget(summ)
    lines += level_budget_md(lb, path_md.with_name("ladder.csv"))
    lb.to_csv(path_md.with_name("convergence_levels.csv"), index=False)
    text = "\n".join(lines) + "\n"
    path_md.write_text(text)
    plot(summ, path_png)
    return text


def real_beads_md(summ: pd.DataFrame) -> list[str]:
    """The grain-size axes extrapolated to the paper's beads (R/d = REAL_R_OVER_D) and to h -> 0, with the spread
    of the fit through the points drawn within their standard errors; where an axis has fewer than three points,
    says so.  Only points with every seed of the axis enter a fit (as in ``grain_level``: a point short of its
    seeds has no scatter to carry into the spread); those left out are named."""
    lines = []
    for name in ORDER:
        ax = AXES[name]
        if ax.key != "r_over_d" or name not in set(summ.study):
            continue
        s_ax = summ[summ.study == name]
        complete = s_ax.groupby(["subject", "value"])["n"].transform("min") >= len(ax.seeds)
        waiting = sorted({(r.subject, float(r.x), int(r.n)) for r in s_ax[~complete].itertuples()})
        s_ax = s_ax[complete]
        rows = []
        for (subject, v_c), s in s_ax.groupby(["subject", "v_c"]):
            s = by_fineness(ax, s)
            for q in ("d", "t_c"):
                e = extrapolate_to(ax, s["x"].tolist(), s[f"{q}_mean"].tolist(), fit_se(s, q).tolist(), REAL_R_OVER_D)
                finest = s.iloc[-1]
                if e is None:
                    rows.append(f"| {subject} | {v_c:g} | {q} | {len(s)} | {fmt(q, finest[f'{q}_mean'])} | - | - | - | "
                                "no power law through the points (fewer than three, or p at a bound) |")
                    continue
                err = finest[f"{q}_mean"] / e["q_at"] - 1
                rows.append(f"| {subject} | {v_c:g} | {q} | {len(s)} | {fmt(q, finest[f'{q}_mean'])} | "
                            f"{fmt(q, e['q_at'])} ({fmt(q, e['q_at_lo']).split()[0]}-{fmt(q, e['q_at_hi']).split()[0]}) | "
                            f"{fmt(q, e['q_inf'])} | {e['p']:.2f} | finest point {100 * err:+.1f} % off; "
                            f"{100 * e['bounded_share']:.0f} % of draws without a power law |")
        lines += [f"## {name}: extrapolated to the paper's beads\n",
                  f"q = q_inf + A (d/R)^p through the points of {ax.name} (least squares; p searched over "
                  f"{P_RANGE[0]:g}-{P_RANGE[1]:g}, a fit whose best p sits at a bound is no power law and is not "
                  f"used), read at the paper's R/d = {REAL_R_OVER_D:.0f} (Fig. 2's R = 1.91 cm over the beads' mean "
                  f"0.335 mm) and at d/R -> 0; the range is the 16-84 % spread of the same fit through "
                  f"{EXTRAPOLATION_DRAWS} sets of the points drawn within their standard errors.\n",
                  "| subject | v_c | quantity | points | finest point | at the real beads (16-84 %) | q_inf | p | note |",
                  "|---|---|---|---|---|---|---|---|---|", *rows, ""]
        lines += floor_md(summ, s_ax)
        if waiting:
            lines += ["Not in the fit until they have every seed (" + str(len(ax.seeds)) + "): "
                      + "; ".join(f"{subject} R/d {x:g} ({n} seed{'s' if n > 1 else ''} so far)"
                                  for subject, x, n in waiting) + ".", ""]
    return lines


def floor_md(summ: pd.DataFrame, s_ax: pd.DataFrame) -> list[str]:
    """A paragraph on the points of an axis whose beds settled at the floor, and the bound they are read with."""
    at = s_ax[s_ax["n_floor"] > 0] if "n_floor" in s_ax else s_ax.iloc[0:0]
    if at.empty:
        return []
    bias = floor_bias(summ)
    speeds = sorted({v for v, _ in bias})
    each = "; ".join(f"{q} " + " / ".join(f"{100 * bias[(v, q)]:.1f}" for v in speeds) + " %" for q in FLOOR_QUANTITIES)
    pts = ", ".join(f"R/d {x:g} ({n} of {m} beds)" for x, n, m in
                    sorted({(float(r.x), int(r.n_floor), int(r.n)) for r in at.itertuples()}))
    return [f"Beds settled at the floor of the rolling model: {pts}. Such a bed may hold up to "
            f"{dict(FINE_FLOOR)['settle_floor']:g}x its threshold's kinetic energy, so these points are drawn within "
            f"their standard error and the floor's bound in quadrature: what the {FLOOR_AXIS} axis measured from 1e-5 "
            f"to 1e-6 m g d, or its scatter where larger, at {' / '.join(f'{v:g}' for v in speeds)} m/s: {each}.\n"]


GRAIN_AXIS = "grains-standard"  # the axis a level converged in grain size is chosen on
GRAIN_TOLERANCE = 0.05  # within 5 % of the truth extrapolated to the paper's beads, in d and t_c at 1-5 m/s
GRAIN_QUANTITIES = ("d", "t_c")
GRAIN_LEVEL_COLUMNS = ["value", "x", "worst_error", "worst_at", "error_bound", "core_h_per_case", "n_grains", "seeds",
                       "speeds", "converged", "provisional"]


def grain_points(summ: pd.DataFrame) -> pd.DataFrame:
    """The sphere's points of GRAIN_AXIS that have every seed of the axis: a point short of its seeds has no
    scatter to carry into a truth or a prediction, and waits for them."""
    ax = AXES[GRAIN_AXIS]
    s_ax = summ[(summ.study == ax.name) & (summ.subject == "sphere")] if len(summ) else summ
    return s_ax[s_ax.groupby("value")["n"].transform("min") >= len(ax.seeds)] if len(s_ax) else s_ax


def grain_truth(ax: Axis, s: pd.DataFrame, q: str, draws: int = EXTRAPOLATION_DRAWS,
                x_at: float = REAL_R_OVER_D) -> dict | None:
    """A quantity's truth at the paper's beads along the axis (or its value at another R/d ``x_at``), by the rule
    ``converged_value`` states for every axis: where its last two points agree (flat along the axis) the finest
    point, +/- its standard error (a power law through a flat, noisy quantity is noise); else the power law read at
    ``x_at`` (``extrapolate_to``) with its spread; None where neither holds (not flat, and no power law through the
    points: no truth yet)."""
    s = by_fineness(ax, s)
    if len(s) >= 3 and verdict(ax, s, q)["converged"]:
        last = s.iloc[-1]
        m, se = float(last[f"{q}_mean"]), float(fit_se(s, q).iloc[-1])
        return {"q_at": m, "q_at_lo": m - se, "q_at_hi": m + se, "how": "flat"}
    e = extrapolate_to(ax, s["x"].tolist(), s[f"{q}_mean"].tolist(), fit_se(s, q).tolist(), x_at, draws=draws)
    return None if e is None else {**e, "how": "extrapolated"}


HELD_OUT_SIGMA = 2.0  # a held-out point agrees with its prediction within this many combined standard deviations


def held_out(summ: pd.DataFrame, draws: int = EXTRAPOLATION_DRAWS) -> pd.DataFrame:
    """The truth's rule tested on a point it did not see: per speed and quantity, ``grain_truth`` through every
    complete point of the grain-size axis but the finest, read at the finest, against what the finest measured
    (its mean, within its standard error and any floor bound; the prediction within half its 16-84 % spread);
    and, while the axis has a value finer than its complete points, the same rule through all of them read there
    (a prediction written down before that point is run).  Empty with fewer than three points to predict from."""
    ax = AXES[GRAIN_AXIS]
    s_ax = grain_points(summ)
    done = sorted(set(s_ax["x"])) if len(s_ax) else []
    nxt = [float(v) for v in (*ax.values, *ax.late) if float(v) > max(done, default=math.inf)]
    partial = summ[(summ.study == ax.name) & (summ.subject == "sphere")] if len(summ) and nxt else summ.iloc[:0]
    partial = partial[np.isclose(partial["x"], nxt[0])] if nxt and len(partial) else partial.iloc[:0]
    rows = []
    for v_c, s in (s_ax.groupby("v_c") if len(s_ax) else ()):
        s = by_fineness(ax, s)
        for q in GRAIN_QUANTITIES:
            if len(s) >= 4:
                e = grain_truth(ax, s.iloc[:-1], q, draws, x_at=float(s["x"].iloc[-1]))
                last = s.iloc[-1]
                m, se = float(last[f"{q}_mean"]), float(fit_se(s, q).iloc[-1])
                row = {"v_c": v_c, "quantity": q, "points": len(s) - 1, "x": float(last["x"]), "measured": m,
                       "measured_se": se}
                if e is not None:
                    sigma = math.hypot(se, (e["q_at_hi"] - e["q_at_lo"]) / 2)
                    row.update(predicted=e["q_at"], lo=e["q_at_lo"], hi=e["q_at_hi"], how=e["how"],
                               z=(m - e["q_at"]) / sigma if sigma > 0 else math.nan)
                rows.append(row)
            if nxt and len(s) >= 3:
                e = grain_truth(ax, s, q, draws, x_at=nxt[0])
                row = {"v_c": v_c, "quantity": q, "points": len(s), "x": nxt[0]}
                if e is not None:
                    row.update(predicted=e["q_at"], lo=e["q_at_lo"], hi=e["q_at_hi"], how=e["how"])
                row.update(_provisional(partial, s, v_c, q, row))
                rows.append(row)
    return pd.DataFrame(rows)


def short_se(p, borrowed_sd: float, q: str) -> float:
    """The standard error of ``q`` at a summary row ``p`` short of its seeds: ``borrowed_sd`` (the finest complete
    point's seed scatter; one seed has none of its own) over the root of its seeds, with its own floor and grading
    bounds in quadrature (an unknown one as none: ``_provisional`` says so)."""
    return math.sqrt((np.nan_to_num(borrowed_sd) / math.sqrt(int(p["n"]))) ** 2
                     + float(p.get(f"{q}_floor", 0.0)) ** 2 + np.nan_to_num(float(p.get(f"{q}_grading", 0.0))) ** 2)


def is_provisional(g: pd.DataFrame) -> pd.Series:
    """Which rows of a grain_level table (or its CSV, read back) are points short of their seeds."""
    if "provisional" not in g:
        return pd.Series(False, index=g.index)
    return g["provisional"].astype(str).str.lower().eq("true")


def _provisional(partial: pd.DataFrame, s: pd.DataFrame, v_c: float, q: str, row: dict) -> dict:
    """What a point short of its seeds measured so far at ``v_c``, against the prediction in ``row``: its mean over
    the seeds it has, its scatter borrowed from the finest complete point's seeds (one seed has none of its own; the
    same beds' construction a size coarser) over the root of its seeds, with its own floor and grading bounds; the
    agreement is provisional.  Nothing where no such point has rows at that speed."""
    g = partial[np.isclose(partial["v_c"], v_c)]
    if g.empty:
        return {}
    p, finest = g.iloc[0], s.iloc[-1]
    grading = float(p.get(f"{q}_grading", 0.0))
    se = short_se(p, float(finest.get(f"{q}_sd", math.nan)), q)
    out = {"measured": float(p[f"{q}_mean"]), "measured_se": se, "seeds": int(p["n"]),
           "grading_known": bool(np.isfinite(grading))}
    if np.isfinite(row.get("predicted", math.nan)):
        sigma = math.hypot(se, (row["hi"] - row["lo"]) / 2)
        out["z"] = (out["measured"] - row["predicted"]) / sigma if sigma > 0 else math.nan
    return out


def held_out_md(h: pd.DataFrame) -> list[str]:
    """The held-out table: what the points before the finest predicted for it, and what it measured."""
    if h.empty:
        return []
    lines = [f"## {GRAIN_AXIS}: the finest point held out\n",
             "The rule that gives the truth at the paper's beads (a quantity flat over the last two points: the finer "
             "one +/- its standard error; else the power law through the points, its 16-84 % spread over draws "
             "within their standard errors), applied to the points before the finest and read at the finest R/d, "
             "against what the finest measured (its mean +/- its standard error, and the floor's bound where its "
             f"beds settled at the floor, the second coarser zone's where its bed grades further); agrees: within "
             f"{HELD_OUT_SIGMA:g} combined standard deviations (the prediction's as half its spread). A point not yet "
             "measured shows its prediction only: it was written down before the point ran. A point short of its "
             "seeds shows what its seeds measured so far (n of them), its scatter borrowed from the finest complete "
             "point's seeds: provisional.\n",
             "| v_c | quantity | from points | at R/d | predicted (range) | how | measured | agrees |",
             "|---|---|---|---|---|---|---|---|"]
    for r in h.itertuples():
        q = r.quantity
        pred = (f"{fmt(q, r.predicted)} ({fmt(q, r.lo).split()[0]}-{fmt(q, r.hi).split()[0]})"
                if np.isfinite(getattr(r, "predicted", math.nan)) else "no rule through the points")
        how = getattr(r, "how", None)
        measured = getattr(r, "measured", math.nan)
        if np.isfinite(measured):
            n = getattr(r, "seeds", math.nan)
            short = f" ({int(n)} of {len(AXES[GRAIN_AXIS].seeds)} seeds)" if np.isfinite(n) else ""
            meas = f"{fmt(q, measured)} +/- {fmt(q, r.measured_se).split()[0]}{short}"
            z = getattr(r, "z", math.nan)
            agrees = (f"{'yes' if abs(z) <= HELD_OUT_SIGMA else 'no'} ({z:+.1f} sd)" if np.isfinite(z) else "-")
            agrees += ", provisional" if short and np.isfinite(z) else ""
            known = getattr(r, "grading_known", True)
            if isinstance(known, (bool, np.bool_)) and not known:
                agrees += " (its grading's bound not yet measured: not in its sd)"
        else:
            meas, agrees = "not yet", "-"
        lines.append(f"| {r.v_c:g} | {q} | {r.points} | {r.x:g} | {pred} | {how if isinstance(how, str) else '-'} "
                     f"| {meas} | {agrees} |")
    return lines + [""]


def grain_truths(summ: pd.DataFrame, draws: int = EXTRAPOLATION_DRAWS) -> dict:
    """{(v_c, q): grain_truth at the paper's beads} over the complete points of the grain-size axis, every speed and
    quantity; empty while any of them has no truth."""
    ax = AXES[GRAIN_AXIS]
    s_ax = grain_points(summ)
    truth = {}
    for v_c, s in (s_ax.groupby("v_c") if len(s_ax) else ()):
        s = by_fineness(ax, s)
        for q in GRAIN_QUANTITIES:
            e = grain_truth(ax, s, q, draws)
            if e is None:
                return {}
            truth[(float(v_c), q)] = e
    return truth


def needed_x(truth: dict, tolerance: float = GRAIN_TOLERANCE) -> tuple[float, str] | None:
    """(R/d, where) a point would need for each extrapolated quantity's power law, through the points' means, to
    come within ``tolerance`` of its own value at the paper's beads, and stay within it for every finer grain: the
    largest over the speeds and quantities of ``truth`` (a flat one needs nothing finer).  A guide from the fitted
    form, not a measurement (the form is tested by the held-out point); None where nothing is extrapolated."""
    ax = AXES[GRAIN_AXIS]
    xs = np.geomspace(1.0, REAL_R_OVER_D, 4001)
    h = np.array([_h(ax, x) for x in xs])
    need = []
    for (v_c, q), e in truth.items():
        if e.get("how") != "extrapolated":
            continue
        far = np.nonzero(np.abs((e["q_inf"] + e["a"] * h ** e["p"]) / e["q_at"] - 1) > tolerance)[0]
        # the law meets its own value at the beads (the grid's last point), so a point beyond the tolerance has a finer one
        need.append((float(xs[far[-1] + 1]) if len(far) else float(xs[0]), f"{q} at {v_c:g} m/s"))
    return max(need) if need else None


def grain_level(summ: pd.DataFrame, draws: int = EXTRAPOLATION_DRAWS, truth: dict | None = None) -> pd.DataFrame:
    """Each point of the standard level's grain-size axis against the truth extrapolated to the paper's beads
    (``grain_truth`` at REAL_R_OVER_D, per speed and quantity): the worst error over d and t_c at every speed,
    where it is, the largest |error| within the extrapolations' 16-84 % spreads and, for a point whose beds settled at
    the floor, within its own bound (``with_floor_bound``): how well the error is known; the point's cost a case and its fewest seeds; converged = the worst error within GRAIN_TOLERANCE.  Only points with
    every seed of the axis count.  Empty while any speed and quantity has no truth (fewer than three points, or
    neither flat nor a power law through them); ``truth``: ``grain_truths`` already drawn."""
    ax = AXES[GRAIN_AXIS]
    s_ax = grain_points(summ)
    truth = grain_truths(summ, draws) if truth is None else truth
    if s_ax.empty or not truth:
        return pd.DataFrame(columns=GRAIN_LEVEL_COLUMNS)
    rows = []
    for value, s in s_ax.groupby("value", sort=False):
        row = _level_row(value, s, truth)
        if row is not None:
            rows.append({**row, "converged": bool(abs(row["worst_error"]) <= GRAIN_TOLERANCE), "provisional": False})
    # a finer point short of its seeds: what its seeds measured so far against the same truth (not one it made),
    # over the speeds it has, its scatter borrowed from the finest complete point (``_provisional``); never named
    finest = by_fineness(ax, s_ax).iloc[-1]["x"]
    sd = {(float(r["v_c"]), q): float(r.get(f"{q}_sd", math.nan))
          for _, r in s_ax[np.isclose(s_ax["x"], finest)].iterrows() for q in GRAIN_QUANTITIES}
    s_all = summ[(summ.study == ax.name) & (summ.subject == "sphere")]
    for value, s in s_all[s_all["x"] > finest].groupby("value", sort=False):
        row = _level_row(value, s, {k: e for k, e in truth.items() if np.isclose(s.v_c, k[0]).any()}, sd)
        if row is not None:
            rows.append({**row, "converged": False, "provisional": True})
    return pd.DataFrame(rows).sort_values("x").reset_index(drop=True) if rows else pd.DataFrame(columns=GRAIN_LEVEL_COLUMNS)


def _level_row(value, s: pd.DataFrame, truth: dict, borrowed_sd: dict | None = None) -> dict | None:
    """A point's worst error against ``truth`` ({(v_c, q): grain_truth}) over its speeds and quantities, the largest
    |error| within the truth's spread and the point's own bounds (its floor's; with ``borrowed_sd``, {(v_c, q): sd},
    a short point's standard error, ``short_se``), its cost and seeds; None where a speed of ``truth`` has no row or
    ``truth`` is empty."""
    errs = []
    for (v_c, q), e in truth.items():
        r = s[np.isclose(s.v_c, v_c)]
        if r.empty:
            return None
        m = float(r.iloc[0][f"{q}_mean"])
        own = (float(r.iloc[0].get(f"{q}_floor", 0.0)) if borrowed_sd is None  # its bound where beds are at the floor
               else short_se(r.iloc[0], borrowed_sd.get((v_c, q), math.nan), q))
        ends = [(m + sign * own) / t - 1 for t in (e["q_at_lo"], e["q_at_hi"]) if np.isfinite(t) and t
                for sign in (-1, 1)]
        errs.append((m / e["q_at"] - 1, ends, v_c, q))
    if not errs:
        return None
    worst = max(errs, key=lambda t: abs(t[0]))
    bound = max(abs(x) for err, ends, _, _ in errs for x in [err, *ends])
    speeds = sorted({v for _, _, v, _ in errs})
    return {"value": value, "x": float(s["x"].iloc[0]), "worst_error": worst[0],
            "worst_at": f"{worst[3]} at {worst[2]:g} m/s", "error_bound": bound,
            "core_h_per_case": float(s["core_s"].median()) / 3600, "n_grains": int(s["n_grains"].median()),
            "seeds": int(s["n"].min()), "speeds": " / ".join(f"{v:g}" for v in speeds)}


# Fig. 2 and the held-out spheres (the paper's sphere campaigns the scorecard scores; the containers and the disk
# are other scenes) at the level converged in grain size, with replicate beds for their scatter
LEVEL_CAMPAIGNS = ("fig2-bronze-depth", "steel-radius-series", "nylon-density-series", "steel-geff-series",
                   "fig11-apeak", "fig13-astop")
LEVEL_REPLICATES = 3


def level_scene(x: float) -> dict:
    """The [scene] of the grain-size axis' point at R/d ``x``: the axis' reductions, its grains (and at the finest
    points the settling floor)."""
    return AXES[GRAIN_AXIS].scene_at(float(x))


def level_scorecard(x: float) -> tuple[str, dict[str, float]]:
    """(the scorecard command that runs Fig. 2 and the held-out spheres at the axis' point R/d ``x``, {campaign:
    core-hours by the plan}): the paper's campaigns at the axis' level and scene, LEVEL_REPLICATES beds each."""
    ax = AXES[GRAIN_AXIS]
    scene = level_scene(x)
    command = (f"campaign scorecard --level {ax.level} " + " ".join(f"--scene {k}={v:g}" for k, v in scene.items())
               + f" --campaigns {','.join(LEVEL_CAMPAIGNS)} --replicates {LEVEL_REPLICATES}")
    data = paper.paper_spec_data(ax.level, scene, None, only=LEVEL_CAMPAIGNS, replicates=LEVEL_REPLICATES)
    costs = {stem: benchlib.plan_core_hours(parse_spec(d, source=str(paper.PAPER_DIR / f"{stem}.toml")))[0]
             for stem, d in data.items()}
    return command, costs


def level_scorecard_md(x: float) -> str:
    """A paragraph: the command that scores Fig. 2 and the held-out spheres at R/d ``x``, and what it costs."""
    command, costs = level_scorecard(x)
    each = ", ".join(f"{stem} {h:.1f}" for stem, h in costs.items())
    return (f"Fig. 2 and the held-out spheres at R/d {x:g}: `{command} --run -j 2` ({sum(costs.values()):.0f} "
            f"core-hours by the plan: {each}); for a cluster, `--write-specs DIR` writes them as specs.\n")


def pick_grain_level(g: pd.DataFrame):
    """(the point named, whether it is within GRAIN_TOLERANCE) of a grain_level table: the cheapest converged point,
    else the closest one; None for an empty table.  The one rule the report and the ladder both state."""
    g = g[~is_provisional(g)]  # a point short of its seeds is shown, never named
    if g.empty:
        return None
    ok = g[g["converged"].astype(bool)]
    if ok.empty:
        return g.loc[g["worst_error"].abs().idxmin()], False
    return ok.loc[ok["core_h_per_case"].idxmin()], True


def grain_level_md(g: pd.DataFrame, summ: pd.DataFrame, truth: dict | None = None) -> list[str]:
    """The level converged in grain size: the cheapest point of the axis within GRAIN_TOLERANCE, or why none is
    (with ``truth``, ``grain_truths``: where the fits put a point within it, ``needed_x``)."""
    ax = AXES[GRAIN_AXIS]
    lines = [f"## The level converged in grain size ({GRAIN_AXIS})\n"]
    if g.empty:
        s_ax = summ[summ.study == ax.name] if len(summ) else summ
        have = s_ax.groupby("x")["n"].min().to_dict() if len(s_ax) else {}
        pts = ", ".join(f"{v:g}" + (f" (n={n} of {len(ax.seeds)})" if n < len(ax.seeds) else "")
                        for v, n in sorted(have.items()))
        return lines + [f"Not yet: the truth needs at least three points of the axis at every speed, each with its "
                        f"{len(ax.seeds)} seeds (the power law through them extrapolated to the paper's beads, or the "
                        f"finest point of a quantity flat along the axis); measured so far: "
                        f"{pts or 'none'} of {', '.join(f'{v:g}' for v in ax.values)}.\n"]
    lines += [f"Each point's worst error over {' and '.join(GRAIN_QUANTITIES)} at every speed against the truth at "
              f"the paper's beads (R/d = {REAL_R_OVER_D:.0f}): the power law's value there (previous section), or, for "
              "a quantity flat along the axis (its last two points agree within their scatter: the rule every axis' "
              "converged value follows), its finest point; the largest |error| "
              "within the extrapolations' 16-84 % spreads (and the floor's bound on a point at the floor), and its cost a case (impact and its share of the bed, "
              f"measured); converged: the worst error within {100 * GRAIN_TOLERANCE:g} %. A finer point short of its "
              "seeds is shown against the same truth (the complete points' own), over the speeds it has, its scatter "
              "borrowed from the finest complete point's seeds in its bound: provisional, and never the one named.\n",
              "| R/d | worst error (where) | within the spread | core-hours a case | grains | seeds | converged |",
              "|---|---|---|---|---|---|---|"]
    for (_, r), short in zip(g.iterrows(), is_provisional(g)):
        seeds, verdict_cell = f"{r['seeds']}", "yes" if r["converged"] else "no"
        if short:
            seeds = f"{r['seeds']} of {len(ax.seeds)}"
            verdict_cell = f"provisional (at {r['speeds']} m/s; not named until its seeds are in)"
        lines.append(f"| {r['x']:g} | {100 * r['worst_error']:+.1f} % ({r['worst_at']}) | {100 * r['error_bound']:.1f} % "
                     f"| {r['core_h_per_case']:.2f} | {r['n_grains']:,} | {seeds} | {verdict_cell} |")
    best, converged = pick_grain_level(g)
    if not converged:
        need = needed_x(truth) if truth else None
        where = ("" if need is None else
                 f" The power laws through the points' means come within {100 * GRAIN_TOLERANCE:g} % of their values at "
                 f"the paper's beads from R/d {need[0]:.0f} on ({need[1]} the last; a guide from the fitted form, not a "
                 "measurement).")
        lines.append(f"\nNo point is within {100 * GRAIN_TOLERANCE:g} %: the closest, R/d {best['x']:g}, is "
                     f"{100 * best['worst_error']:+.1f} % off; finer grains than the axis reaches are needed.{where}\n")
    else:
        known = "known within" if best["error_bound"] <= GRAIN_TOLERANCE else "not known within"
        lines.append(f"\nConverged in grain size: R/d {best['x']:g} ({GRAIN_AXIS}: {dict(ax.scene)}), worst error "
                     f"{100 * best['worst_error']:+.1f} % ({best['worst_at']}), {known} {100 * GRAIN_TOLERANCE:g} % "
                     f"by the extrapolations' spread ({100 * best['error_bound']:.1f} %), "
                     f"{best['core_h_per_case']:.2f} core-hours a case.\n")
    lines.append(level_scorecard_md(best["x"]))
    return lines


# the reductions the grain-size axis runs with, each as bench/refinement.py measured it: (what, study, variant, against)
REDUCTIONS = (("quarter sector (R/d 4.5, draft domain)", "sector-draft", "quarter", "full"),
              ("narrow refined cup in a quarter (R/d 4.5, standard domain)", "refine-standard", "quarter-refined-narrow",
               "quarter"),
              ("both against the full homogeneous scene (R/d 4.5, standard domain)", "refine-standard",
               "quarter-refined-narrow", "full"),
              ("both against the full homogeneous scene (R/d 6, standard domain)", "reduced-rd6", "quarter-refined-narrow",
               "full"),
              ("narrow refined cup in a quarter (R/d 6, standard domain)", "reduced-rd6", "quarter-refined-narrow",
               "quarter"),
              ("a second coarser zone settled in place, as R/d 12 and 18 run (R/d 6, against the one-step cup)",
               "reduced-rd6", "quarter-refined-narrow-2-in-place", "quarter-refined-narrow"),
              ("a second coarser zone settled in place and the cup (R/d 6, against the homogeneous quarter)",
               "reduced-rd6", "quarter-refined-narrow-2-in-place", "quarter"))


def reductions_md(path: Path) -> list[str]:
    """The error of the reductions the grain-size axis runs with (bench/results/refinement_diffs.csv, by
    bench/refinement.py), at the axis' speeds, in d and t_c, and the first two combined as independent: the part of
    the axis' error that is not the grains' size (a bias constant along the axis stays in its extrapolated truth)."""
    if not path.exists():
        return []
    df = pd.read_csv(path)
    speeds = SUBJECTS["sphere"]["v_c"]
    lines = [f"## The reductions' own error, in the budget of {GRAIN_AXIS}\n",
             f"The axis runs in a quarter sector with a narrow refined cup ({dict(AXES[GRAIN_AXIS].scene)}); each "
             "reduction's difference from its homogeneous reference (bench/results/refinement.md: three seeds each, "
             "+/- the standard error of the difference; * beyond two of them). A part of it that falls with d/R "
             "leaves with the extrapolation to the paper's beads; a part that stays is in the extrapolated truth too, "
             "so the error of a level against the truth of the whole, homogeneous bed is the grain size's (next "
             "section) and this one's together.\n",
             "| reduction | quantity | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |", "|---|---|" + "---|" * len(speeds)]
    got = {}
    for what, study, variant, ref in REDUCTIONS:
        sub = df[(df.study == study) & (df.variant == variant) & (df.reference == ref)]
        for q in GRAIN_QUANTITIES:
            cells = []
            for v in speeds:
                r = sub[np.isclose(sub.v_c, v) & (sub.quantity == q)]
                if r.empty:
                    cells.append("-")
                    continue
                r = r.iloc[0]
                got[(study, variant, ref, v, q)] = (float(r["diff"]), float(r["se"]))
                cells.append(f"{100 * r['diff']:+.1f}" + (f" +/- {100 * r['se']:.1f} %" if np.isfinite(r["se"]) else " %")
                             + ("" if bool(r["within"]) or not np.isfinite(r["se"]) else " *"))
            if set(cells) != {"-"}:
                lines.append(f"| {what} | {q} | " + " | ".join(cells) + " |")
    (a, b) = REDUCTIONS[0][1:], REDUCTIONS[1][1:]
    for q in GRAIN_QUANTITIES:
        cells = []
        for v in speeds:
            x, y = got.get((*a, v, q)), got.get((*b, v, q))
            if x is None or y is None:
                cells.append("-")
                continue
            cells.append(f"{100 * ((1 + x[0]) * (1 + y[0]) - 1):+.1f} +/- {100 * math.hypot(x[1], y[1]):.1f} %")
        if set(cells) != {"-"}:
            lines.append(f"| the first two combined (independent) | {q} | " + " | ".join(cells) + " |")
    return lines + [""]


def plot(summ: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    studies = [s for s in ORDER if s in set(summ.study)]
    if not studies:
        return
    fig, axes = plt.subplots(len(studies), len(QUANTITIES), figsize=(3.2 * len(QUANTITIES), 2.5 * len(studies)),
                             squeeze=False)
    units = {"d": ("cm", 100), "t_c": ("ms", 1000), "a_peak": ("m/s^2", 1), "a_stop": ("m/s^2", 1)}
    # one colour a case in every row; a point short of its axis' seeds open (its mean so far, no scatter of its own)
    cases = sorted({(subject, float(v)) for subject, v in zip(summ["subject"], summ["v_c"])})
    colour = {c: f"C{k % 10}" for k, c in enumerate(cases)}
    for i, name in enumerate(studies):
        for j, q in enumerate(QUANTITIES):
            ax = axes[i][j]
            for (subject, v_c), s in summ[summ.study == name].groupby(["subject", "v_c"]):
                s = s.sort_values("x")
                u, f = units[q]
                marker, c = ("o" if subject == "sphere" else "s"), colour[(subject, float(v_c))]
                ax.errorbar(s["x"], f * s[f"{q}_mean"], yerr=f * s[f"{q}_se"].fillna(0), marker=marker, ms=4,
                            capsize=2, color=c, label=f"{subject} {v_c:g} m/s")
                short = s[s["n"] < len(AXES[name].seeds)]
                if len(short):
                    ax.plot(short["x"], f * short[f"{q}_mean"], marker, ms=5, mfc="white", color=c, zorder=3,
                            label="_short")
            ax.set_xlabel(f"{name} ({AXES[name].unit})", fontsize=8)
            ax.set_ylabel(f"{q} ({units[q][0]})", fontsize=8)
            if AXES[name].resolution != "none" and name in ("modulus", "settle"):
                ax.set_xscale("log")
            ax.tick_params(labelsize=7)
            if i == 0 and j == 0:
                ax.legend(fontsize=6, title="open: short of its seeds", title_fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="store_true", help="run what is missing, then report")
    ap.add_argument("--only-report", action="store_true", help="report what is done, run nothing")
    ap.add_argument("--rerun", action="store_true", help="run points again although results exist by parameters (older templates)")
    ap.add_argument("--study", default=",".join(ORDER), help="comma-separated axes, in this order")
    ap.add_argument("--subject", default="sphere,disk")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--grain-wall", type=float, default=4.5, help="wall factor of the grain-size study")
    ap.add_argument("--values", default=None, help="comma-separated values of the axes to run (e.g. 6.0), the others "
                    "left as they are (a point too large for this machine goes to bench/specs/)")
    ap.add_argument("--write-spec", default=None, metavar="AXIS=VALUE",
                    help="write bench/specs/convergence-AXIS-VALUE.toml (one point, for a cluster) and stop")
    ap.add_argument("--seeds", default=None, help="with --run: only these of each point's seeds (e.g. 1,2 now and 3 "
                    "in a later session); the report gives each point's n")
    args = ap.parse_args()
    if args.write_spec:
        axis, _, value = args.write_spec.partition("=")
        if axis not in AXES:
            ap.error(f"--write-spec {args.write_spec}: unknown axis {axis!r}; allowed: {', '.join(ORDER)}")
        try:
            number = float(value)
        except ValueError:
            ap.error(f"--write-spec {args.write_spec}: the value must be a number")
        print(write_cluster_spec(axis, number, args.subject.split(",")[0], args.grain_wall))
        return 0
    studies = [s for s in args.study.split(",") if s]
    unknown = [s for s in studies if s not in AXES]
    if unknown:
        ap.error(f"unknown study {unknown}; allowed: {', '.join(ORDER)}")
    subjects = args.subject.split(",")
    root = benchlib.runs_root(args.runs)
    if args.run:
        try:
            values = {v if v == REAL else float(v) for v in args.values.split(",")} if args.values else None
        except ValueError:
            ap.error(f"--values {args.values}: numbers or '{REAL}', comma-separated")
        try:
            seeds = {int(s) for s in args.seeds.split(",")} if args.seeds else None
        except ValueError:
            ap.error(f"--seeds {args.seeds}: whole numbers, comma-separated (a point's seeds are 1, 2, 3)")
        run(studies, subjects, root, args.jobs, args.grain_wall, rerun=args.rerun, values=values, seeds=seeds)
    df = collect(list(ORDER), list(SUBJECTS), root, args.grain_wall)
    if df.empty:
        print("nothing finished yet")
        return 1
    benchlib.RESULTS.mkdir(parents=True, exist_ok=True)
    df.to_csv(benchlib.RESULTS / "convergence.csv", index=False)
    print(report(df, benchlib.RESULTS / "convergence.md", benchlib.RESULTS / "convergence.png", args.grain_wall))
    return 0


if __name__ == "__main__":
    sys.exit(main())
