"""A hostile user's inputs and a failing machine's faults, each refused or healed with a clear word.

Each test here is one defect found by probing the tool as a hostile user would: it failed before the fix
(identities that alias, impossible scenes accepted, cost without a guard, internal errors on input, faults that
stopped a status) and names the spec key or file in what it expects.
"""

import copy
import os
import textwrap
import time
import tomllib

import pytest
from conftest import REPO

from campaign.errors import RunError, SetupError, SpecError
from campaign.machine import Machine
from campaign.model.seeds import primes_for
from campaign.model.spec import MAX_SEED, load_spec, parse_spec
from campaign.plan import MAX_CASES, make_plan
from campaign.read.cost import BudgetError, check_budget, plan_cost
from campaign.read.progress import Display
from campaign.run import local, tasks as run_tasks
from campaign.run.local import check_ranks
from campaign.run.tasks import tasks_for
from campaign.rundir.layout import case_label, find_runs_root
from campaign.rundir.store import effective_state, is_done, write_status

TINY = tomllib.loads((REPO / "campaigns" / "tiny.toml").read_text())


def spec(**changes) -> dict:
    d = copy.deepcopy(TINY)
    for path, value in changes.items():
        node = d
        *head, last = path.split("__")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = value
    return d


def refused(data, key_pattern):
    with pytest.raises(SpecError) as exc:
        make_plan(parse_spec(data, source="hostile.toml"), "v")
    assert key_pattern in str(exc.value), str(exc.value)
    return str(exc.value)


# ---------------------------------------------------------------- identity without aliasing

def test_seeds_map_one_to_one_onto_liggghts_seeds():
    assert primes_for(1) != primes_for(100001) and primes_for(0) != primes_for(100000)
    seen = set()
    for s in [*range(0, 4000), *range(99_000, 101_000), *range(MAX_SEED - 1000, MAX_SEED + 1)]:
        p = primes_for(s)
        assert len(set(p)) == 12 and not seen & set(p) and all(10_000 < x < 2**31 for x in p)
        seen |= set(p)
    beds = make_plan(parse_spec(spec(bed__seed=1)), "v").beds[0].params.seeds, \
        make_plan(parse_spec(spec(bed__seed=100001)), "v").beds[0].params.seeds
    assert beds[0] != beds[1]
    with pytest.raises(SpecError, match=r"bed.seed = 500001: out of range: an integer in \[0, 500000\]"):
        parse_spec(spec(bed__seed=MAX_SEED + 1))


def test_case_labels_and_aliases_never_collide(tmp_path):
    s = parse_spec(spec(sweep__v_c=[1.0, 1.0000001], sweep__g_eff=[9.81, 9.8100001]))
    plan = make_plan(s, "v")
    _, impacts = tasks_for(plan, tmp_path, "v", prepare=False)
    assert len({t.alias for t in impacts}) == 4 and len({case_label(i.case) for i in plan.impacts}) == 4
    assert any("v1.0000001" in t.alias for t in impacts) and any("_g9.8100001" in t.alias for t in impacts)
    assert any(t.alias.startswith("steel-sphere-1.3_v1_g9.81_") for t in impacts)  # 1.0 still reads "1"


def test_an_inline_entry_may_not_take_a_catalogue_id_nor_twin_a_catalogue_entry():
    steel = {"id": "steel-sphere-1.3", "shape": "sphere", "radius": 0.03, "mass": 0.9, "material": "steel"}
    with pytest.raises(SpecError, match=r"sweep.impactor\[0\].id = 'steel-sphere-1.3': is a catalogue id"):
        parse_spec(spec(sweep__impactor=[steel]))
    from campaign.model.catalog import IMPACTORS

    cat = IMPACTORS["steel-sphere-1.3"]
    twin = {"id": "my-steel", "shape": cat.shape, "radius": cat.radius, "mass": cat.mass, "material": cat.material}
    with pytest.raises(SpecError, match=r"sweep.impactor = .*duplicate"):
        parse_spec(spec(sweep__impactor=["steel-sphere-1.3", twin]))
    with pytest.raises(SpecError, match=r"bed.container.id = 'pvc-bucket': is a catalogue id"):
        parse_spec(spec(bed__container={"id": "pvc-bucket", "diameter": 0.2, "height": 0.2}))


# ---------------------------------------------------------------- impossible scenes

def test_impossible_scenes_are_refused_naming_the_key():
    wide = {"id": "wide", "shape": "sphere", "radius": 0.15, "mass": 10.0, "material": "steel"}
    refused(spec(sweep__impactor=[wide]), "sweep.impactor[0] = 'wide': is 30 cm wide: it does not fit")
    dense = {"d_min": 0.001, "d_max": 0.0012, "bulk_density": 20000.0, "packing_fraction": 0.31}
    refused(spec(bed__material=dense), "bed.material.bulk_density = 20000.0: with packing_fraction 0.31 gives grains")
    shallow = {"id": "tray", "diameter": 0.285, "height": 0.1, "fill_depth": 0.006}
    refused(spec(bed__container=shallow), "bed.container.fill_depth = 0.006: is under 2 of the largest grains")
    with pytest.raises(SpecError, match="run.ranks_per_run = 1024: is over 4x this machine's"):
        check_ranks(parse_spec(spec(run__ranks_per_run=1024)))
    warned = []
    check_ranks(parse_spec(spec(run__ranks_per_run=(os.cpu_count() or 1) + 1)), warned.append)
    assert warned and "more than this machine's" in warned[0]


# ---------------------------------------------------------------- numbers, nesting, files

@pytest.mark.parametrize("key", ["sweep__v_c", "bed__seed", "run__ranks_per_run"])
def test_a_401_digit_integer_is_out_of_range_not_an_internal_error(key):
    with pytest.raises(SpecError, match="out of range"):
        parse_spec(spec(**{key: 10**400}))


def test_nesting_thousands_deep_is_refused(tmp_path):
    nested = [1.0]
    for _ in range(5000):
        nested = [nested]
    with pytest.raises(SpecError, match=r"sweep.v_c\[0\] = <a list too large to show>"):
        parse_spec(spec(sweep__v_c=nested))
    f = tmp_path / "deep.toml"
    f.write_text((REPO / "campaigns" / "tiny.toml").read_text().replace("v_c = [1.0, 2.0, 3.0]",
                                                                          "v_c = " + "[" * 5000 + "1.0" + "]" * 5000))
    with pytest.raises(SpecError, match="deep.toml.: nests arrays or tables too deeply"):
        load_spec(f)


def test_spec_files_that_are_not_regular_or_too_large_are_refused_and_a_bom_is_read(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    t0 = time.time()
    with pytest.raises(SpecError, match="is not a regular file"):
        load_spec(fifo)
    with pytest.raises(SpecError, match="is not a regular file"):
        load_spec("/dev/zero")
    assert time.time() - t0 < 5
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    with pytest.raises(SpecError, match="bytes; a spec has at most"):
        load_spec(big)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + (REPO / "campaigns" / "tiny.toml").read_bytes())
    assert load_spec(bom).name == "tiny"


def test_negative_zero_is_zero_in_names():
    s = parse_spec(spec(scene={"wall_depth_factor": -0.0}))
    assert make_plan(s, "v").impacts[0].scene.fidelity == "tiny[wall_depth_factor=0]"


def test_a_runs_folder_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "runs"
    f.write_text("not a folder")
    with pytest.raises(SetupError, match="--runs .*: is not a folder"):
        find_runs_root(REPO / "campaigns" / "tiny.toml", f)


# ---------------------------------------------------------------- cost without a guard

def test_a_sweep_too_large_to_plan_is_refused_at_once():
    t0 = time.time()
    big = spec(sweep__v_c=[0.1 + 0.001 * k for k in range(1000)], sweep__g_eff=[1.0 + 0.01 * k for k in range(1000)],
               sweep__seed=list(range(1000)))
    del big["bed"]["seed"]
    with pytest.raises(SpecError, match=rf"sweep = .*makes 1,000,000,000 cases; at most {MAX_CASES:,}"):
        make_plan(parse_spec(big), "v")
    assert time.time() - t0 < 10


def test_a_campaign_past_its_budget_is_refused_before_anything_is_written(tmp_path):
    s = parse_spec(spec(scene={"r_over_d": 50.0}))
    plan = make_plan(s, "v")
    cost = plan_cost(plan, Machine(), tmp_path / "tiny", "v")
    assert cost.core_hours_todo > s.run.max_core_hours and cost.grains_max > 1e6
    with pytest.raises(BudgetError, match=r"max_core_hours = 12.*--yes"):
        check_budget(s, cost)
    check_budget(s, cost, yes=True)
    snaps = parse_spec(spec(output={"snapshot_interval": 2e-5}, run={"max_disk_gb": 0.1}))
    c2 = plan_cost(make_plan(snaps, "v"), Machine(), None, "v")
    assert c2.disk_bytes > 1e8  # 242 MB landed for one tiny impact at this interval
    with pytest.raises(BudgetError, match=r"GB of disk against \[run\] max_disk_gb = 0.1"):
        check_budget(snaps, c2)


def test_run_refuses_past_the_budget_and_writes_no_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(Machine, "version", lambda self: "v")
    s = parse_spec(spec(scene={"r_over_d": 50.0}))
    with pytest.raises(BudgetError):
        local.run_campaign(s, tmp_path / "runs", Machine(), log=lambda *a: None)
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("params.json"))


def test_run_folders_are_made_as_runs_start(tmp_path):
    plan = make_plan(parse_spec(spec()), "v")
    beds, impacts = tasks_for(plan, tmp_path / "tiny", "v", prepare=False)
    assert not (tmp_path / "tiny").exists()
    run_tasks.prepare_task(impacts[0])
    assert (impacts[0].run_dir / "params.json").is_file() and not beds[0].run_dir.exists()
    assert (tmp_path / "tiny" / "cases" / impacts[0].alias).is_symlink()


def test_a_disk_under_the_free_space_floor_is_refused_with_the_numbers(tmp_path, monkeypatch):
    import collections
    import shutil

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(RunError, match="disk full: only 1,000 bytes free on the disk of .*nothing was started"):
        local.check_free_space(tmp_path, 1e6)


# ---------------------------------------------------------------- faults

def test_a_done_status_without_digests_is_damaged_not_done(tmp_path):
    write_status(tmp_path, "done")
    assert effective_state(tmp_path) == "damaged" and not is_done(tmp_path)
    from campaign.rundir.store import verified_state

    state, damage = verified_state(tmp_path)
    assert state == "damaged" and "records no digests" in str(damage[0])


def test_a_blocked_run_is_not_counted_as_minus_one_running(tmp_path):
    plan = make_plan(parse_spec(spec()), "v")
    beds, impacts = tasks_for(plan, tmp_path, "v", prepare=False)
    d = Display("tiny", tmp_path, beds + impacts, lambda *a: None, live=False)
    d.start(beds[0].name)
    d.end(beds[0].name, "failed")
    for t in impacts:
        d.end(t.name, "blocked")
    assert "0 running" in d.summary() and "-1" not in d.summary()


def test_an_unreadable_run_folder_is_one_damaged_run_in_the_status(tmp_path, monkeypatch):
    from campaign.read.status import status_report

    monkeypatch.setattr(Machine, "version", lambda self: "v")
    s = parse_spec(spec())
    plan = make_plan(s, "v")
    cdir = tmp_path / "tiny"
    beds, impacts = tasks_for(plan, cdir, "v")
    victim = impacts[0].run_dir
    (victim / "batch.json").mkdir()  # reading it fails (IsADirectoryError), as a PermissionError would
    write_status(victim, "failed", reason="x")
    (victim / "status.json").chmod(0o000)
    rep = status_report(s, tmp_path, Machine())
    states = {r["run"]: r["state"] for r in rep["runs"]}
    assert states[victim.name] == "damaged" and sum(v == "pending" for v in states.values()) == len(states) - 1


def test_plan_prints_the_sweep_grains_core_hours_and_disk(tmp_path):
    from conftest import campaign_cli

    (tmp_path / "runs").mkdir()
    f = tmp_path / "snap.toml"
    f.write_text((REPO / "campaigns" / "tiny.toml").read_text() + "\n[output]\nsnapshot_interval = 0.001\n")
    out = campaign_cli("plan", f, check=True).stdout
    assert "sweep: 3 case(s); largest run" in out and " grains" in out
    assert "to run: 4 of 4 runs, ~" in out and "core-hours and ~" in out and "GB of disk (snapshots included)" in out
    assert "budget 12 core-hours, 20 GB" in out


def test_sigterm_while_the_command_starts_is_explained_not_silent():
    """The handlers come before the command line's imports (campaign.entry): a SIGTERM in those first
    moments exits 143 with a word, where it used to kill the process silently (-15)."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "campaign"
    proc = subprocess.Popen([str(exe), "plan", str(REPO / "campaigns" / "tiny.toml")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)  # past the interpreter's own start, within the imports (~1 s) or the plan
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode in (143, 0), (proc.returncode, err)
    if proc.returncode == 143:
        assert "stopped by SIGTERM" in err, err


def test_a_sigterm_after_the_command_is_done_is_ignored_whichever_thread_it_reaches():
    """The fault loop's find (seed 2, twice): a SIGTERM to a `campaign run` that had done its work killed it
    silently (-15).  A signal mask was the first mend, but a mask is one thread's: a thread started before it
    takes the signal, and Python's shutdown restores the default action.  Now the signals are ignored."""
    import subprocess
    import sys

    script = textwrap.dedent("""
        import os, signal, sys, threading, time
        from campaign.signals import hold_until_exit, terminate_as_interrupt
        terminate_as_interrupt()
        threading.Thread(target=time.sleep, args=(5,), daemon=True).start()  # a worker, signals not blocked
        hold_until_exit()
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.3)
        threading.Thread(target=lambda: (time.sleep(0.2), os.kill(os.getpid(), signal.SIGTERM)), daemon=True).start()
        sys.exit(7)  # the command's own status, whatever arrives while the interpreter shuts down
    """)
    for _ in range(3):
        p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=REPO)
        assert p.returncode == 7, (p.returncode, p.stderr)


def test_an_impact_that_never_pressed_on_the_bed_is_flagged_not_a_result():
    import numpy as np

    from campaign.kinds.impact import run_checks

    p = make_plan(parse_spec(spec()), "v").impacts[0].params
    n = 50
    t = np.linspace(0, 0.05, n)
    hist = {"t": t, "z": 0.2 - 0.0 * t, "z_low": np.full(n, 0.19), "v_z": np.zeros(n), "F_z": np.zeros(n),
            "dt_over_rayleigh": np.zeros(n), "dt_over_hertz": np.zeros(n), "overlap_max": np.zeros(n),
            "ke_grains": np.zeros(n)}
    bed = {"z_surface": 0.1, "d_min": 0.002}
    q = {"impacted": False, "arrested": False, "d": float("nan")}
    assert "no-impact" in {c["name"] for c in run_checks(hist, q, p, bed)}
