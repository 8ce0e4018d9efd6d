import json
import multiprocessing
import os

import pytest

from campaign.errors import SetupError
from campaign.plan import make_plan
from campaign.spec import parse_spec
from campaign.store import (atomic_write, campaign_lock, effective_state, read_status, run_hash, run_identity,
                            write_status)

SPEC = {"name": "t", "fidelity": "tiny", "bed": {"material": "glass-beads", "container": "pvc-bucket"},
        "sweep": {"impactor": ["steel-sphere-1.3"], "v_c": [1.0, 2.0]}}


def test_atomic_write_replaces_whole_files(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write(p, "one")
    atomic_write(p, "two")
    assert p.read_text() == "two"
    assert [x.name for x in tmp_path.iterdir()] == ["a.txt"]


def test_identity_is_stable_and_sensitive():
    plan = make_plan(parse_spec(SPEC), "v1")
    a, _ = run_identity(plan.impacts[0].params, "v1")
    assert a == run_identity(make_plan(parse_spec(SPEC), "v1").impacts[0].params, "v1")[0]
    assert a != run_identity(plan.impacts[1].params, "v1")[0]  # another speed
    assert a != run_identity(plan.impacts[0].params, "v2")[0]  # another LIGGGHTS
    files = {"in.x": "run 1\n"}
    assert run_hash("bed", {"a": 1}, files, "v") != run_hash("bed", {"a": 1}, {"in.x": "run 2\n"}, "v")


def test_impacts_share_their_bed():
    plan = make_plan(parse_spec(SPEC), "v1")
    assert len(plan.beds) == 1 and {i.params.bed_dir for i in plan.impacts} == {
        "bed-" + run_identity(plan.beds[0].params, "v1")[0][:12]}
    # the shared bed is sized for the most demanding impact
    assert plan.beds[0].params.bed_depth == pytest.approx(max(i.scene.bed_depth for i in plan.impacts))


def test_status_states(tmp_path):
    assert effective_state(tmp_path) == "pending"
    write_status(tmp_path, "running", runner_pid=os.getpid())
    assert effective_state(tmp_path) == "running"
    write_status(tmp_path, "running", runner_pid=2**22 + 12345)  # no such process
    assert effective_state(tmp_path) == "interrupted"
    write_status(tmp_path, "done")
    assert effective_state(tmp_path) == "done"
    (tmp_path / "status.json").write_text("{torn")
    assert read_status(tmp_path)["reason"] == "corrupt-status"


def _hold_lock(path, ready, release):
    with campaign_lock(path):
        ready.set()
        release.wait(10)


def test_second_holder_of_the_campaign_lock_is_refused(tmp_path):
    ctx = multiprocessing.get_context("fork")
    ready, release = ctx.Event(), ctx.Event()
    p = ctx.Process(target=_hold_lock, args=(tmp_path, ready, release))
    p.start()
    try:
        assert ready.wait(10)
        with pytest.raises(SetupError, match="locked by pid"):
            with campaign_lock(tmp_path):
                pass
    finally:
        release.set()
        p.join(10)
    with campaign_lock(tmp_path):
        pass
