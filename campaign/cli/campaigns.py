"""The commands of a campaign's life: catalog, plan, run, status, results, reduce, gc."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from .. import api
from ..read.progress import fmt_progress, fmt_seconds
from ..read.scheduler import SCHEDULER_CLASSES
from ..rundir.state import State
from .common import again

MAX_ROWS_SHOWN = 60  # `campaign results` prints at most this many rows (all go to --csv)


def cmd_catalog(args) -> int:
    cat = api.catalog()
    if args.json:
        print(json.dumps({table: ({k: v.to_dict() for k, v in entries.items()} if table != "sources" else entries)
                          for table, entries in cat.items()}, indent=1))
        return 0
    print("Materials (Table I; DEM grains are spheres)")
    print(f"  {'id':16s} {'size mm':>12s} {'bulk kg/m3':>10s} {'repose':>6s} {'rho_p':>7s} {'E_dem Pa':>9s} {'e':>4s} {'mu':>4s} {'mu_r':>5s} rolling")
    for m in cat["materials"].values():
        print(f"  {m.id:16s} {m.d_min * 1e3:5.3g}-{m.d_max * 1e3:<6.3g} {m.bulk_density:10.0f} {m.repose_deg:5.0f}d "
              f"{m.particle_density:7.0f} {m.youngs_modulus:9.2g} {m.restitution:4.2f} {m.friction:4.2f} {m.rolling_friction:5.2f} "
              f"{m.rolling_model}")
    print("\nImpactors (Table II and the text)")
    print(f"  {'id':26s} {'shape':6s} {'R cm':>6s} {'m g':>8s} {'rho_s g/cm3':>11s}  material")
    for i in cat["impactors"].values():
        print(f"  {i.id:26s} {i.shape:6s} {i.radius * 100:6.3g} {i.mass * 1000:8.4g} {i.density / 1000:11.3g}  {i.material}"
              + (f"  ({i.note})" if i.note else ""))
    print("\nContainers (Table III and the text)")
    print(f"  {'id':18s} {'diam cm':>7s} {'height cm':>9s} {'fill cm':>7s}  wall")
    for c in cat["containers"].values():
        print(f"  {c.id:18s} {c.diameter * 100:7.3g} {c.height * 100:9.3g} {c.fill_depth * 100:7.3g}  {c.material}"
              + (f"  ({c.note})" if c.note else ""))
    print("\nContact partners (impactor and wall materials)")
    for s in cat["solids"].values():
        print(f"  {s.id:10s} E_real {s.youngs_modulus_real:8.2g} Pa  nu {s.poisson:4.2f}  e {s.restitution_with_grains:4.2f}  "
              f"mu {s.friction_with_grains:4.2f}")
    print("\nSources and assumptions")
    for k, v in cat["sources"].items():
        print(f"  {k}: {v}")
    return 0


def cmd_plan(args) -> int:
    p = api.plan(args.spec, args.runs)
    spec, root, rows, version, note, machine = (p["spec"], p["root"], p["rows"], p["liggghts_version"], p["note"],
                                                p["machine"])
    if args.json:
        print(json.dumps({"campaign": spec.name, "fidelity": spec.fidelity, "liggghts_version": version,
                          "runs_root": str(root), "runs": rows}, indent=1))
        return 0
    if note:
        print(f"note: {note}; run names below assume LIGGGHTS version 'unknown'")
    print(f"campaign {spec.name}: fidelity {spec.fidelity}, {sum(r['kind'] == 'bed' for r in rows)} bed(s), "
          f"{sum(r['kind'] == 'impact' for r in rows)} impact(s); runs in {root / spec.name}")
    if p["level_note"]:
        print(f"note: {p['level_note']}")
    for r in rows:
        if r["kind"] == "bed":
            ds = "/".join(f"{d * 1e3:.2f}" for d in r["grain_diameters"])
            print(f"  {r['run']}  {r['state']:11s} bed: {r['grains']:>7d} grains (d = {ds} mm), radius "
                  f"{r['bed_radius'] * 100:.1f} cm{' (real wall)' if r['wall_is_real'] else ''}, depth {r['bed_depth'] * 100:.1f} cm, "
                  f"dt {r['timestep']:.2e} s, ~{r['core_seconds']:.0f} core-s"
                  + (f"; a {r['sector']:g} degree sector between frictionless planes" if r["sector"] < 360 else ""))
            for k, z in enumerate(r["zones"]):
                ds = "/".join(f"{d * 1e3:.2f}" for d in z["grain_diameters"])
                where = ("the rest of the bed" if k == len(r["zones"]) - 1 else
                         f"r < {z['radius'] * 100:.1f} cm, above {z['z_bottom'] * 100:.1f} cm")
                print(f"      zone {k + 1}: {z['grains']:>7d} grains (d = {ds} mm), {where}; settled below "
                      f"{z['settle_ke']:.3g} J a grain (its own grains' m g d"
                      + (", counted over whatever lies in its place)" if r["settle_in_place"] else ")"))
            if r["settle_floor"] > 0:
                print(f"      still settling past step {r['floor_after_steps']:,} (of {r['steps_min']:,} at least, "
                      f"{r['steps_cap']:,} at most): settled once below {r['settle_floor']:g}x its threshold "
                      "(the floor of a rolling model whose grains at rest never come below it)")
            if r["sector"] < 360 or r["zones"]:  # a whole homogeneous bed is cut evenly; a reduced one is not
                b = r["balance"]
                print(f"      on {' / '.join(map(str, b))} MPI ranks its grains are "
                      f"{' / '.join(f'{v:.2f}' for v in b.values())} balanced (an even share over the busiest "
                      "rank's: LIGGGHTS 3.8 cuts the box in equal slabs, without load balancing; the run pads the box "
                      "where no grain is, so that the slabs fall where the grains are)")
    for r in rows:
        if r["kind"] == "impact":
            print(f"  {r['run']}  {r['state']:11s} {r['impactor']} v_c {r['v_c']:g} m/s g {r['g_eff']:g}: "
                  f"{r['grains']} grains (x{r['coarse_graining']:.3g} coarse-grained, d_mean {r['d_mean'] * 1e3:.2f} mm), "
                  f"bed r {r['bed_radius'] * 100:.1f} cm{' (real wall)' if r['wall_is_real'] else ''} x "
                  f"{r['bed_depth'] * 100:.1f} cm{' (real fill)' if r['bottom_is_real'] else ''}, "
                  f"dt {r['timestep']:.2e} s ({r['dt_fraction']:g} of min(T_R {r['rayleigh_time']:.2e}, "
                  f"T_H {min(r['hertz_time_gg'], r['hertz_time_gi']):.2e}))"
                  + (f", contacts x{r['stiffening']:.3g} stiffer than the bed's (fast impact)" if r['stiffening'] != 1.0 else "")
                  + f", cap {r['duration_cap'] * 1e3:.0f} ms = "
                  f"{r['impact_steps']} steps (early stop at rest), skin {r['skin'] * 1e3:.2f} mm (neighbour check "
                  f"every step), output every {r['output_every']} steps, d_pred {r['predicted_depth'] * 100:.1f} cm, "
                  f"t0_pred {r['predicted_t0'] * 1e3:.0f} ms, "
                  f"{r['particle_steps']:.2e} particle-steps, ~{r['core_seconds']:.0f} core-s")
    total = sum(r["core_seconds"] for r in rows)
    todo = [r for r in rows if r["state"] != State.DONE]
    todo_s, disk = sum(r["core_seconds"] for r in todo), sum(r["disk_bytes"] for r in todo)
    print(f"  sweep: {p['sweep_size']:,} case(s); largest run {max((r['grains'] for r in rows), default=0):,} grains")
    print(f"  to run: {len(todo)} of {len(rows)} runs, ~{todo_s / 3600:.2f} core-hours and ~{disk / 1e9:.3g} GB of disk"
          f"{' (snapshots included)' if spec.snapshot_interval else ''}; budget {spec.run.max_core_hours:g} core-hours,"
          f" {spec.run.max_disk_gb:g} GB ([run] max_core_hours, max_disk_gb; `run --yes` goes past it)")
    print(f"  estimated: {total - todo_s:.0f} core-seconds done, {todo_s:.0f} to run ({todo_s / 60:.1f} core-minutes): "
          f"{machine.cost_note()} (bench/results/throughput.md)")
    return 0


def cmd_run(args) -> int:
    live = {"auto": None, "live": True, "plain": False}[args.progress]
    summary = api.run(args.spec, args.runs, jobs=args.jobs, wait=args.wait, live=live, yes=args.yes)
    spec = summary["spec"]
    failed = [k for k, v in summary["attempted"].items() if v != State.DONE]
    if summary["attempted"]:
        n_done = sum(v == State.DONE for v in summary["attempted"].values())
        print(f"campaign {spec.name}: {n_done} run(s) finished now, {summary['done_before']} before, "
              f"{len(failed)} failed or blocked (see: {again(args, 'status')})")
    return 1 if failed else 0


def cmd_status(args) -> int:
    rep = api.status(args.spec, args.runs)
    if args.json:
        print(json.dumps(rep, indent=1, default=str))
        return 0
    counts = ", ".join(f"{v} {k}" for k, v in sorted(rep["counts"].items()))
    print(f"campaign {rep['campaign']} ({rep['dir']}): {counts}")
    if rep.get("level_note"):
        print(f"note: {rep['level_note']}")
    if rep.get("runner_note"):
        print(f"note: {rep['runner_note']}")
    eta = rep.get("eta") or {}
    if eta.get("runs_left"):
        on = (f"the runner's {eta['cores']} core(s)" if eta["runner_alive"] else
              f"this machine's {eta['cores']} core(s), once run")
        print(f"left: {eta['runs_left']} run(s), ~{fmt_seconds(eta['core_seconds_left'])} of core time, "
              f"~{fmt_seconds(eta['wall_s'])} on {on} (the cost model, and each running run's own pace)")
    if args.detailed:
        print(f"  {'state':11s} {'case':36s} {'progress, or wall time':60s} {'flags':24s} run")
        for r in rep["runs"]:
            what = fmt_progress(r["progress"]) if r.get("progress") else (
                f"{r['wall_time']:.0f} s" if r.get("wall_time") else (r.get("reason") or ""))
            if r.get("left_s") is not None:
                what = (what + "; " if what else "") + f"~{fmt_seconds(r['left_s'])} of core time left"
            flags = ",".join(c["name"] for c in r["checks"])
            print(f"  {r['state']:11s} {r['label']:36s} {what:60s} {flags:24s} {r['run']}")  # whole, never cut
    for r in rep["runs"] if not args.detailed else []:
        if r["state"] == State.RUNNING and r.get("progress"):
            print(f"  running     {r['label']} [{r['run']}]: {fmt_progress(r['progress'])}")
        if r["state"] in (State.QUEUED, State.RUNNING) and r.get("job_id"):
            print(f"  {r['state']:11s} {r['label']} [{r['run']}]: job {r['job_id']}")
        if r["state"] in SCHEDULER_CLASSES:
            print(f"  {r['state']:11s} {r['label']} [{r['run']}]: job {r.get('job_id')} ended without finishing the "
                  f"run: {SCHEDULER_CLASSES[r['state']]} (resubmit with: {again(args, 'submit', '--retry-failed')})")
        if r["state"] in (State.FAILED, State.INTERRUPTED):
            why = r["reason"] or r["state"]
            print(f"  {r['state']:11s} {r['label']} [{r['run']}]: {why}"
                  + (f" -- {r['detail']}" if r["detail"] else "")
                  + (f" [{r['lines'][0][:140]}]" if r["lines"] else ""))
        if r["state"] == State.DAMAGED:
            print(f"  damaged     {r['label']} [{r['run']}]: {'; '.join(r['damage']) or r['detail']}"
                  f" (`{again(args, 'run')}` re-derives it, or redoes it if its raw output is damaged)")
        if r.get("waits_for"):
            print(f"  waiting     {r['label']} [{r['run']}]: for {r['waits_for']}")
        for c in r["checks"]:
            print(f"  flagged     {r['label']} [{r['run']}]: {c['name']}: {c['detail']}")
    if rep["orphans"]:
        print(f"note: {len(rep['orphans'])} run folder(s) in {rep['dir']} belong to no case of this spec "
              f"(an older template or LIGGGHTS, or another spec of the same name): {again(args, 'gc')} lists them; "
              f"{again(args, 'run')} adopts the done ones whose decks the present templates render the same")
    stale = sum(bool(r.get("stale")) for r in rep["runs"])
    if stale:
        print(f"note: {stale} impact(s) have results from another post-processor: {again(args, 'reduce')} re-derives them")
    return 0


def cmd_results(args) -> int:
    df = api.results(args.spec, args.runs, h5=args.h5, corrected=args.corrected, per_case=args.per_case)
    damaged = df.attrs.get("damaged", [])
    if damaged:
        print(f"note: {len(damaged)} damaged run(s) left out: "
              + "; ".join(f"{d['run']} ({', '.join(d['damage'])})" for d in damaged[:5])
              + (" ..." if len(damaged) > 5 else "") + f" (`campaign run {args.spec}` mends them)")
    if args.h5:
        print(f"wrote {len(df)} runs with their histories to {args.h5}")
    if args.csv:
        out = Path(args.csv)
        out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(out, index=False)
        print(f"wrote {len(df)} rows to {out}")
    if df.empty:
        print(f"campaign {df.attrs.get('campaign', args.spec)}: no finished impacts yet")
        return 0
    cols = (["impactor", "v_c", "g_eff", "n_runs", "d", "d_sd", "t_c", "t_c_sd", "a_peak", "a_peak_sd", "a_stop",
             "a_stop_sd", "flags"] if args.per_case else
            ["impactor", "v_c", "g_eff", "seed", "d", "t_c", "a_peak", "a_stop", "v_c_measured", "flags"])
    if args.corrected is not None and not args.per_case:
        cols = ["impactor", "v_c", "g_eff", "seed", "d", "d_corrected", "d_corrected_err", "t_c", "t_c_corrected",
                "t_c_corrected_err", "corrected_extrapolated", "flags"]
    cols = [c for c in cols if c in df]
    shown = df[cols] if len(df) <= MAX_ROWS_SHOWN else pd.concat([df[cols].head(MAX_ROWS_SHOWN // 2),
                                                                 df[cols].tail(MAX_ROWS_SHOWN // 2)])
    units = df.attrs.get("units", {})
    shown = shown.rename(columns={c: f"{c} ({units[c]})" for c in cols if units.get(c) not in (None, "", "1")})
    with pd.option_context("display.width", 200, "display.max_columns", 20, "display.max_colwidth", 40):
        print(shown.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if len(df) > MAX_ROWS_SHOWN:
        print(f"... {len(df)} rows in all, the first and last {MAX_ROWS_SHOWN // 2} shown (every row: --csv FILE)")
    return 0


def cmd_reduce(args) -> int:
    n = api.reduce_campaign(args.spec, args.runs, everything=args.all, log=print)
    print(f"re-derived {n} run(s)")
    return 0


def cmd_gc(args) -> int:
    found = api.gc(args.spec, args.runs, remove=args.remove)
    for p in found:
        print(f"  {'removed' if args.remove else 'orphan '} {p}")
    print(f"{len(found)} orphan run folder(s)"
          + ("" if args.remove or not found else f"; remove them with: campaign gc {args.spec} --remove"))
    return 0
