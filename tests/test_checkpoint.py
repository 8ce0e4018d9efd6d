"""A settling bed's checkpoints: written without changing the bed, verified before an attempt goes on from one, and
the work of every attempt counted in its cost.  Pure logic, then the real LIGGGHTS on the tiny bed."""

import dataclasses
import hashlib
import re
import threading
from pathlib import Path

import pytest
from conftest import REPO, needs_liggghts

from campaign.errors import SetupError
from campaign.kinds.bed import CHECKPOINTS, checkpoint_every, checkpoint_variables, last_checkpoint
from campaign.kinds.deck import fmt_num
from campaign.machine import Machine
from campaign.model.spec import load_spec
from campaign.outputs.logstats import run_stats
from campaign.plan import make_plan
from campaign.run.attempt import execute_run
from campaign.run.tasks import Task

SETTLED_RE = re.compile(r"^CAMPAIGN settled step (\d+) ke_mean (\S+)", re.MULTILINE)


@pytest.fixture(scope="module")
def bed_params():
    plan = make_plan(load_spec(REPO / "campaigns" / "tiny.toml"), "any")
    return plan.beds[0].params


def checkpoint_line(step, timestep, slot):
    return f"CAMPAIGN checkpoint step {step} timestep {fmt_num(timestep)} file bed.checkpoint.{slot}\n"


def write_checkpoint(rd: Path, slot: int, content: bytes, digest: str | None = None):
    (rd / f"bed.checkpoint.{slot}").write_bytes(content)
    digest = digest or hashlib.sha256(content).hexdigest()
    (rd / f"bed.checkpoint.{slot}.sha256").write_text(f"{digest}  bed.checkpoint.{slot}\n")


# ---------------------------------------------------------------- pure: which checkpoint, how often

def test_an_attempt_goes_on_from_the_last_checkpoint_its_screen_names(tmp_path, bed_params):
    dt = bed_params.timestep
    write_checkpoint(tmp_path, 0, b"zero")
    write_checkpoint(tmp_path, 1, b"one")
    (tmp_path / "stdout.txt").write_text(checkpoint_line(1000, dt, 0) + "Step ...\n" + checkpoint_line(2000, dt, 1)
                                         + "   2379  1515 1e-3\n")
    point = last_checkpoint(tmp_path, bed_params)
    assert point["step"] == 2000 and point["slot"] == 1 and point["file"] == "bed.checkpoint.1"
    v = checkpoint_variables(bed_params, 1, Machine(), point)
    assert v["resume_slot"] == "1"
    assert checkpoint_variables(bed_params, 1, Machine(), None)["resume_slot"] == "-1"


@pytest.mark.parametrize("damage", ["cut-short", "no-digest", "gone", "other-timestep", "no-line"])
def test_a_checkpoint_that_cannot_be_trusted_is_not_gone_on_from(tmp_path, bed_params, damage):
    dt = bed_params.timestep
    content = b"restart" * 100
    write_checkpoint(tmp_path, 1, content)
    line = checkpoint_line(2000, dt / 2 if damage == "other-timestep" else dt, 1)
    (tmp_path / "stdout.txt").write_text("" if damage == "no-line" else line)
    if damage == "cut-short":  # a write killed half-way: the file is not the one the digest was taken of
        (tmp_path / "bed.checkpoint.1").write_bytes(content[:300])
    elif damage == "no-digest":
        (tmp_path / "bed.checkpoint.1.sha256").unlink()
    elif damage == "gone":
        (tmp_path / "bed.checkpoint.1").unlink()
    assert last_checkpoint(tmp_path, bed_params) is None


def test_an_older_checkpoint_is_not_gone_on_from_when_the_last_one_is_damaged(tmp_path, bed_params):
    dt = bed_params.timestep
    write_checkpoint(tmp_path, 0, b"zero")
    write_checkpoint(tmp_path, 1, b"one", digest="0" * 64)  # the last one's digest does not match
    (tmp_path / "stdout.txt").write_text(checkpoint_line(1000, dt, 0) + checkpoint_line(2000, dt, 1))
    assert last_checkpoint(tmp_path, bed_params) is None


def test_checkpoints_come_every_so_many_minutes_in_whole_checks(bed_params):
    p = dataclasses.replace(bed_params, n_grains_estimate=100_000, min_settle_steps=10_000, max_settle_steps=10_000_000,
                            check_every=1000)
    m = Machine(checkpoint_minutes=10.0)
    every = checkpoint_every(p, 2, m)
    assert every % 1000 == 0
    expected = 600 * m.throughput_bed * 2 / 100_000  # ten minutes of two ranks at the cost model's pace
    assert expected <= every < expected + 1000
    assert checkpoint_every(p, 4, m) == pytest.approx(2 * every, abs=1000)
    assert checkpoint_every(p, 2, Machine(checkpoint_minutes=0)) == 0
    # a bed that settles before its first checkpoint would be due writes none
    assert checkpoint_every(dataclasses.replace(p, max_settle_steps=10_000 + every), 2, m) == 0


@pytest.mark.parametrize("text", ["ten", "-1", "inf", "nan"])
def test_a_bad_checkpoint_interval_in_the_environment_names_it(monkeypatch, text):
    monkeypatch.setenv("CAMPAIGN_CHECKPOINT_MINUTES", text)
    with pytest.raises(SetupError, match="CAMPAIGN_CHECKPOINT_MINUTES"):
        Machine.from_env()


def test_a_run_s_cost_counts_the_screens_of_the_attempts_it_went_on_from(tmp_path):
    loop = "Loop time of {} on 2 procs for {} steps with 1000 atoms\n"
    (tmp_path / "stdout.part1.txt").write_text(loop.format(10.0, 5000))
    (tmp_path / "stdout.part2.txt").write_text(loop.format(4.0, 2000))
    (tmp_path / "stdout.txt").write_text(loop.format(6.0, 3000))
    (tmp_path / "stdout.partx.txt").write_text(loop.format(100.0, 1))  # not a part
    s = run_stats(tmp_path)
    assert s["core_seconds"] == pytest.approx(40.0) and s["steps"] == 10_000


def test_a_run_s_cost_is_the_cpu_it_was_given_where_a_loaded_machine_stretched_its_loops(tmp_path):
    """Each screen's cores alone: its loops' core-seconds (wall x ranks), or the runner's CPU line where that is
    less (a screen that was starved: 12 core-s of loops, 7 of CPU); a screen with more CPU than loops (set-up
    outside the loops) and one with no CPU line (a killed runner's) count their loops."""
    loop = "Loop time of {} on 2 procs for {} steps with 1000 atoms\n"
    (tmp_path / "stdout.part1.txt").write_text(loop.format(6.0, 3000) + "CAMPAIGN cpu 7.000 s\n")
    (tmp_path / "stdout.part2.txt").write_text(loop.format(4.0, 2000))
    (tmp_path / "stdout.txt").write_text(loop.format(5.0, 5000) + "\nCAMPAIGN cpu 10.500 s\n")
    s = run_stats(tmp_path)
    assert s["loop_core_seconds"] == pytest.approx(30.0)
    assert s["core_seconds"] == pytest.approx(7.0 + 8.0 + 10.0)
    assert s["cpu_seconds"] != s["cpu_seconds"]  # unknown: one screen has no CPU line
    assert s["particle_steps_per_core_second"] == pytest.approx(1e7 / 25.0)


# ---------------------------------------------------------------- the real LIGGGHTS

def bed_task(root: Path, name: str, base, **changes) -> Task:
    """The tiny campaign's bed (``base``) as a task of its own folder, its parameters changed."""
    rd = root / name
    rd.mkdir(parents=True)
    return Task(name, rd, dataclasses.replace(base, **changes), ())


def short_bed(root: Path, name: str, base) -> Task:
    """The tiny bed given too little time to settle: it stops not settled after three checkpoints a check apart."""
    return bed_task(root, name, base, max_settle_steps=base.min_settle_steps + 4 * base.check_every)


def settled(rd: Path):
    return SETTLED_RE.search((rd / "stdout.txt").read_text()).groups()


@needs_liggghts
def test_checkpoints_leave_the_settling_bed_step_for_step_as_it_was(tmp_path, bed_params):
    plain, saved = bed_task(tmp_path, "plain", bed_params), bed_task(tmp_path, "saved", bed_params)
    stop = threading.Event()
    a = execute_run(plain, Machine(checkpoint_minutes=0), 1, 0, 300, stop, lambda m: None)
    b = execute_run(saved, Machine(checkpoint_minutes=1e-4), 1, 0, 300, stop, lambda m: None)
    assert a["state"] == b["state"] == "done"
    assert "CAMPAIGN checkpoint" not in (plain.run_dir / "stdout.txt").read_text()
    assert len(re.findall(r"^CAMPAIGN checkpoint", (saved.run_dir / "stdout.txt").read_text(), re.MULTILINE)) >= 3
    assert settled(plain.run_dir) == settled(saved.run_dir)  # the same step, the same energy to every digit
    assert not any((saved.run_dir / f).exists() for f in CHECKPOINTS)  # a done bed keeps none


@needs_liggghts
def test_a_bed_given_more_time_goes_on_from_its_checkpoint(tmp_path, bed_params):
    p = bed_params
    task = short_bed(tmp_path, "short", p)
    log = []
    st = execute_run(task, Machine(checkpoint_minutes=1e-4), 1, 4, 300, threading.Event(), log.append)
    first, second = st["attempts"][:2]
    assert first["class"] == "not-settled" and "resumed_from_step" not in first
    assert second["resumed_from_step"] == 1 + p.min_settle_steps + 3 * p.check_every  # the pour's step, the fall, 3 checks
    assert st["state"] == "done", st["attempts"]
    assert any("from its checkpoint at step" in line for line in log)
    rd = task.run_dir
    assert re.search(r"^CAMPAIGN resumed step \d+ atoms \d+", (rd / "stdout.txt").read_text(), re.MULTILINE)
    parts = sorted(rd.glob("stdout.part*.txt"))
    assert len(parts) == len(st["attempts"]) - 1
    assert run_stats(rd)["steps"] > int(settled(rd)[0]) - p.min_settle_steps  # every attempt's steps are counted
    assert not any((rd / f).exists() for f in CHECKPOINTS)


@needs_liggghts
def test_a_damaged_checkpoint_starts_the_bed_afresh(tmp_path, bed_params):
    task = short_bed(tmp_path, "cut", bed_params)
    m = Machine(checkpoint_minutes=1e-4)
    st = execute_run(task, m, 1, 0, 300, threading.Event(), lambda s: None)
    assert st["state"] == "failed" and st["reason"] == "not-settled"
    point = last_checkpoint(task.run_dir, task.params)
    path = task.run_dir / point["file"]
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # cut short, as by a full disk
    st = execute_run(task, m, 1, 0, 300, threading.Event(), lambda s: None)
    assert "resumed_from_step" not in st["attempts"][-1]
    text = (task.run_dir / "stdout.txt").read_text()
    assert "CAMPAIGN resumed" not in text and "CAMPAIGN inserted" in text
