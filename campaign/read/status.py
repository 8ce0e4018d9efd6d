"""What a campaign plans and where each run stands: the tables behind ``plan`` and ``status``.

Read only, and cheap: a run's name comes from its parameters (``campaign.rundir.identity``), never from
rendering; a status reads each run's status.json and, for done impacts, its result.json (for the
flags), checking every recorded file's size and the digest of what it reads.  Runs on disk that no
case of the spec owns (an older template, a removed case) are listed as orphans; ``gc`` removes them.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from ..errors import CampaignError, ReadError, SetupError
from ..kinds import kind_of, label_of, load_params
from ..kinds.impact import is_stale
from ..kinds.ranks import BALANCE_RANKS, decomposition
from ..machine import Machine
from ..model.scene import test_level_note
from ..plan import DOMAIN_FLAGS, STEP_FLAGS, make_plan, redo_plans
from ..rundir.identity import Namer
from ..rundir.integrity import Damage, check
from ..rundir.layout import campaign_dir, case_label, runs_of
from ..rundir.state import State
from ..rundir.store import campaign_lock, effective_state, read_json, read_status, verified_state
from .cost import (bed_disk_bytes, bed_particle_steps, core_seconds, core_seconds_left, eta_seconds, expected_steps,
                   impact_disk_bytes, run_costs)
from .progress import heartbeat_of, progress_of, runner_note
from .scheduler import reconcile


def liggghts_version(machine) -> tuple[str, str | None]:
    """(version, note): 'unknown' and why, where LIGGGHTS is missing (plans still print)."""
    try:
        return machine.version(), None
    except SetupError as exc:
        return "unknown", str(exc)


def plan_rows(spec, root: Path, machine) -> tuple[list[dict], str, str | None]:
    """One row a run of the spec's plan: its scene, cost estimate and state."""

    version, note = liggghts_version(machine)
    name_of = Namer(version)
    plan = make_plan(spec, version)
    cdir = campaign_dir(spec, root)
    rows = []
    for b in plan.beds:
        name = name_of(b.params)
        p = b.params
        psteps = bed_particle_steps(p)
        rows.append({"run": name, "kind": "bed", "state": effective_state(cdir / name), "seed": p.seed,
                     "grains": p.n_grains_estimate, "bed_radius": p.bed_radius, "bed_depth": p.bed_depth,
                     "wall_is_real": p.wall_is_real, "grain_diameters": [d for d, _ in p.grain_bins],
                     "timestep": p.timestep, "steps_min": p.min_settle_steps, "steps_cap": p.max_settle_steps,
                     "particle_steps": psteps, "core_seconds": core_seconds(p, p.n_grains_estimate, machine),
                     "disk_bytes": bed_disk_bytes(p), "sector": p.sector,
                     "settle_floor": p.settle_floor, "floor_after_steps": p.floor_after_steps,
                     "settle_in_place": p.settle_in_place,
                     "balance": {n: decomposition(p, n).balance for n in BALANCE_RANKS},
                     "zones": [{"radius": z.radius, "z_bottom": z.z_bottom, "grains": z.n_grains_estimate,
                                "grain_diameters": [d for d, _ in z.grain_bins], "settle_ke": z.settle_ke}
                               for z in p.zones]})
    for imp in plan.impacts:
        name = name_of(imp.params)
        sc = imp.scene
        rows.append({"run": name, "kind": "impact", "state": effective_state(cdir / name),
                     "impactor": imp.case.impactor.id, "v_c": imp.case.v_c, "g_eff": imp.case.g_eff,
                     "seed": imp.case.seed, "bed": imp.params.bed_dir, **sc.to_dict(),
                     "grains": sc.n_grains, "particle_steps": sc.impact_particle_steps,
                     "core_seconds": core_seconds(imp.params, sc.n_grains, machine),
                     "disk_bytes": impact_disk_bytes(imp.params, sc.n_grains)})
    return rows, version, note


def _labelled(plans) -> list[tuple[object, str]]:
    """(params, the case it answers as people name it) of every run of the plans."""

    out = [(b.params, label_of(b.params)) for pl in plans for b in pl.beds]
    out += [(i.params, case_label(i.case) + (" (redo)" if i.params.redo_of else "")) for pl in plans for i in pl.impacts]
    return out


def _run_row(cdir: Path, name: str, params, label: str) -> dict:
    """One run's row of the status: read from its status.json, every recorded file's size checked."""

    rd = cdir / name
    st = read_status(rd) or {}
    state, damage = verified_state(rd, status=st)  # a stat of every recorded file
    checks, version = st.get("checks"), st.get("post_version")
    checked = kind_of(params).checked
    if checked and state == State.DONE and checks is None:
        checks, version, damage = _legacy_result(rd, st)  # finished before the status carried its checks
        state = State.DAMAGED if damage else state
    row = {"run": name, "kind": params.kind, "state": state, "dir": rd, "label": label,
            "stale": checked and state == State.DONE and is_stale({"post_version": version}),
            "reason": st.get("reason"), "detail": st.get("detail"), "lines": st.get("lines") or [],
            "attempts": len(st.get("attempts") or []), "checks": checks or [], "damage": [str(d) for d in damage],
            "wall_time": st.get("wall_time"), "ranks": st.get("ranks")}
    if state == State.RUNNING:

        try:
            effective = load_params(rd)  # a retry's halved step counts in steps of its own
        except ReadError:
            effective = params
        row["progress"] = progress_of(rd, effective, st.get("started"))
    return row


def _legacy_result(rd: Path, st: dict):
    """(checks, post_version, damage) from result.json, verified, for runs whose status lacks them."""

    damage = check(rd, st.get("digests"), names=("result.json",), full=True)
    if damage:
        return [], None, damage
    try:
        res = read_json(rd / "result.json") or {}
    except ReadError:
        return [], None, [Damage("result.json", "unreadable JSON")]
    return res.get("checks", []), res.get("post_version"), []


def status_report(spec, root: Path, machine=None) -> dict:
    """Counts by state, and per run: state, reason, flags, damage; orphans on disk; the scheduler's view."""

    version, _ = liggghts_version(machine or Machine.from_env())
    name_of = Namer(version)
    plan = make_plan(spec, version)
    cdir = campaign_dir(spec, root)
    plans = [plan]
    if spec.run.redo_flagged:

        plans += redo_plans(spec, version, plan, flagged_impacts(plan, cdir, version))
    runs, owned, needs = [], set(), {}
    for params, label in _labelled(plans):
        name = name_of(params)
        owned.add(name)
        try:
            runs.append(_run_row(cdir, name, params, label))
        except (OSError, ReadError) as exc:  # one unreadable run folder is one damaged run, not a stopped status
            runs.append({"run": name, "kind": params.kind, "state": State.DAMAGED, "dir": cdir / name, "label": label,
                         "stale": False, "reason": "unreadable", "detail": str(exc), "lines": [], "attempts": 0,
                         "checks": [], "damage": [str(exc)], "wall_time": None})
        needs[name] = getattr(params, "bed_dir", None)
    _merge_scheduler(runs)
    hb = heartbeat_of(cdir)
    eta = _eta(runs, plans, name_of, machine or Machine.from_env(), hb, needs)
    state = {r["run"]: r["state"] for r in runs}
    for r in runs:
        bed = needs[r["run"]]
        if bed and r["state"] != State.DONE and state.get(bed) in (State.DAMAGED, State.FAILED, State.INTERRUPTED):
            again = "campaign submit --retry-failed" if (cdir / bed / "batch.json").exists() else "campaign run"
            r["waits_for"] = f"its bed {bed} ({state[bed]}): it runs again first ({again})"
    counts: dict[str, int] = {}
    for r in runs:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
        r["dir"] = str(r["dir"])
    return {"campaign": spec.name, "dir": str(cdir), "counts": counts, "runs": runs,
            "orphans": [str(p.name) for p in orphans(cdir, owned)], "level_note": test_level_note(spec.fidelity),
            "runner": hb, "runner_note": runner_note(hb), "eta": eta}


def _eta(runs: list[dict], plans, name_of, machine, hb: dict | None, needs: dict) -> dict:
    """What is left: each run's core-seconds to go (``left_s`` on its row: the cost model's estimate, or, once it
    steps, its expected steps at its own pace) and the wall time on the runner's cores (this machine's when no
    runner is alive)."""
    model = {name_of(p): (c, expected_steps(p, machine)) for pl in plans for p, c, _, _ in run_costs(pl, machine)}
    left, ranks = {}, {}
    for r in runs:
        if r["state"] == State.DONE or r["run"] not in model:
            continue
        estimate, expected = model[r["run"]]
        ranks[r["run"]] = int(r.get("ranks") or 1) if r["state"] == State.RUNNING else 1
        r["left_s"] = left[r["run"]] = core_seconds_left(estimate, expected, r.get("progress"), ranks[r["run"]])
    alive = bool(hb and hb.get("alive"))
    cores = int((hb or {}).get("cores") or 0) if alive else 0
    cores = cores or os.cpu_count() or 1
    return {"core_seconds_left": sum(left.values()), "runs_left": len(left), "cores": cores, "runner_alive": alive,
            "wall_s": eta_seconds(left, needs, ranks, cores)}


def _merge_scheduler(runs: list[dict]) -> None:
    submitted = [r["dir"] for r in runs if r["state"] != State.DONE and (r["dir"] / "batch.json").exists()]
    if not submitted:
        return

    try:
        merged = reconcile(submitted)
    except CampaignError as exc:
        print(f"note: cannot ask the scheduler ({exc}); showing the run folders' own states", file=sys.stderr)
        return
    for r in runs:
        if r["dir"] in merged and r["state"] != State.DAMAGED:
            r["state"] = merged[r["dir"]]
            try:
                r["job_id"] = (read_json(r["dir"] / "batch.json") or {}).get("job_id")
            except ReadError:
                r["job_id"] = None


def orphans(cdir: Path, owned: set[str]) -> list[Path]:
    """Run folders in a campaign folder that no run of the current plan owns."""

    return [p for p in runs_of(cdir) if p.name not in owned]


def gc(spec, root: Path, remove: bool = False, machine=None) -> list[Path]:
    """The orphan run folders of a campaign (removed with ``remove``, under the campaign's lock)."""

    cdir = campaign_dir(spec, root)
    rep = status_report(spec, root, machine)
    found = [cdir / n for n in rep["orphans"]]
    if remove and found:
        with campaign_lock(cdir):
            for p in found:
                shutil.rmtree(p)
    return found


def flagged_impacts(plan, cdir: Path, version: str) -> dict[int, tuple[str, set[str]]]:
    """{impact index: (run name, flags)} of the plan's done impacts that a redo could improve."""

    out = {}
    name_of = Namer(version)
    for k, imp in enumerate(plan.impacts):
        name = name_of(imp.params)
        res = read_json(cdir / name / "result.json") if effective_state(cdir / name) == State.DONE else None
        flags = {c["name"] for c in (res or {}).get("checks", [])} & (DOMAIN_FLAGS | STEP_FLAGS)
        if flags:
            out[k] = (name, flags)
    return out
