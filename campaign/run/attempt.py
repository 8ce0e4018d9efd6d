"""One run, attempt by attempt: render its decks, start LIGGGHTS, classify a failure by the table of known
messages (``failures``), retry with a small recorded correction (custodian), reduce and check, record done.

``execute_run`` owns the run folder while it runs (its lock), writes ``status.json`` before and after, and leaves
a finished run ``done`` only after its outputs are reduced and written.  Finished runs are never redone.
"""

from __future__ import annotations

import errno
import os
import shutil
import threading
import time
from dataclasses import replace

from ..errors import ReadError, RunError, SetupError
from ..kinds import load_params, scale_steps
from ..machine import Machine
from ..rundir import integrity
from ..rundir.state import State
from ..rundir.store import (atomic_write, is_done, read_status, record_correction, remove_file, repair_inputs, run_lock,
                            write_status)
from . import failures, process
from .heal import heal
from .process import launch, reap_stale
from .tasks import Task, prepare_task

MIN_FREE_BYTES = 1 << 20  # less free space than this after a run: the disk is full


def _read(path) -> str:
    """A run's screen or log as text (empty if LIGGGHTS never wrote it)."""
    try:
        return path.read_text(errors="replace")
    except FileNotFoundError:
        return ""


def halve_timestep(params):
    """Same simulated times with half the step: every step count doubles (snapshots and outputs too)."""
    return scale_steps(params, 2)


def double_settle_time(params):
    return replace(params, max_settle_steps=params.max_settle_steps * 2)


ACTIONS = {"halve-timestep": halve_timestep, "double-settle-time": double_settle_time, "retry": lambda p: p}


def execute_run(task: Task, machine: Machine, ranks: int, max_retries: int, hang_timeout: float,
                stop: threading.Event, log=print, provenance: dict | None = None, wait_lock: bool = False,
                announce: bool = True) -> dict:
    """Run one task to done or failed, retrying recoverable failures; returns its final status.

    ``wait_lock``: if another process runs it, wait for that one to end first (a batch task).
    A full disk stops the campaign (every other run would fail too): RunError.
    """
    try:
        task.run_dir.mkdir(parents=True, exist_ok=True)
        with run_lock(task.run_dir, wait=wait_lock) as mine:
            if not mine:
                log(f"  skip  {task.name}: another process is running it")
                return {"state": State.RUNNING, "reason": "locked by another process"}
            heal(task, log)  # a done run with damaged files is re-derived (stays done) or reset (runs again)
            if is_done(task.run_dir):
                return read_status(task.run_dir)
            return _execute_run(task, machine, ranks, max_retries, hang_timeout, stop, log, provenance, announce)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            try:
                write_status(task.run_dir, State.FAILED, reason="disk-full", detail=str(exc), child=None)
            except OSError:
                pass
            raise RunError("disk full: free space, then run again (finished runs are kept)", run_dir=task.run_dir,
                           reason="disk-full") from None
        raise


def _execute_run(task: Task, machine: Machine, ranks: int, max_retries: int, hang_timeout: float,
                 stop: threading.Event, log, provenance, announce: bool = True) -> dict:
    rd = task.run_dir
    kind = task.kind
    reap_stale(rd)
    prepare_task(task)  # a folder made by hand (tests, bench) gets its params.json too
    for name in repair_inputs(rd, task.params):
        log(f"  heal  {task.name}: {name} damaged before the run started; written again from the plan")
    params = load_params(rd)  # a correction recorded by an earlier attempt or process stays in force
    attempts = []
    if kind.before_run is not None:
        kind.before_run(rd, params)
    for attempt in range(1, max_retries + 2):
        rendered = kind.render(params)
        for fname, text in rendered.items():
            atomic_write(rd / fname, text)
        for stale in kind.outputs + kind.derived:
            remove_file(rd / stale)
        checkpoint = keep_or_clear_checkpoints(rd, kind, params)
        variables = dict(kind.deck_variables(params, ranks)) if kind.deck_variables else {}
        if kind.checkpoint_variables is not None:
            variables.update(kind.checkpoint_variables(params, ranks, machine, checkpoint))
        try:
            cmd = machine.command(kind.deck, ranks, variables or None)
        except SetupError as exc:
            return write_status(rd, State.FAILED, reason="missing-binary", detail=str(exc), attempts=attempts)
        if machine.exposed(ranks):
            log(f"  warn  {task.name}: no network namespace can be made here, so mpirun listens on every interface "
                "while this run lasts (one rank a run would not: ranks_per_run = 1)")
        token = process.new_token()
        write_status(rd, State.RUNNING, runner=process.record(os.getpid()), child=None, started=time.time(),
                     command=cmd, attempt=attempt, ranks=ranks, resumed_from=checkpoint, **(provenance or {}))
        if announce or attempt > 1 or checkpoint:
            how = [f"{ranks} rank{'s' if ranks > 1 else ''}"] + ([f"attempt {attempt}"] if attempt > 1 else [])
            if checkpoint:
                how.append(f"from its checkpoint at step {checkpoint['step']:,}")
            log(f"  start {task.name} ({', '.join(how)})")
        rc, runner_cls, wall, _ = launch(cmd, rd, hang_timeout, stop, env={process.TOKEN_VAR: token, **machine.env()},
                                         on_start=lambda pid: write_status(rd, State.RUNNING,
                                                                           child=process.record(pid, token)))
        screen, logtext = _read(rd / "stdout.txt"), _read(rd / "log.liggghts")
        if shutil.disk_usage(rd).free < MIN_FREE_BYTES:
            # LIGGGHTS does not check its writes: a full disk leaves truncated files and exit 0
            raise OSError(errno.ENOSPC, f"no space left after LIGGGHTS ran in {rd}")
        present = all((rd / o).exists() for o in kind.outputs)
        if runner_cls:
            verdict = failures.Verdict(False, runner_cls, failures.RUNNER_CLASSES.get(runner_cls, runner_cls),
                                       tuple(integrity.screen_lines(screen)[-3:]), tuple(failures.scan_warnings(screen)))
        else:
            verdict = failures.classify(rc, screen, logtext, present)
        record = {"attempt": attempt, "exit_status": rc, "wall_time": wall, "timestep": params.timestep,
                  "class": verdict.cls, "lines": list(verdict.lines), "warnings": list(verdict.warnings),
                  **({"resumed_from_step": checkpoint["step"]} if checkpoint else {})}
        if verdict.ok:
            try:
                summary = kind.reduce(rd, params)
            except (ReadError, ValueError) as exc:
                verdict = failures.Verdict(False, summary_cls(exc), str(exc), (str(exc),), verdict.warnings)
                record.update({"class": verdict.cls, "lines": list(verdict.lines)})
            else:
                attempts.append(record)
                for name in kind.checkpoints:  # done: its checkpoints are not needed again
                    remove_file(rd / name)
                digests = integrity.record(rd, integrity.names_to_record(kind, tuple(rendered)))
                return write_status(rd, State.DONE, reason=None, exit_status=rc, wall_time=wall, finished=time.time(),
                                    attempts=attempts, warnings=list(verdict.warnings), child=None,
                                    effective_timestep=params.timestep, digests=digests, **summary)
        attempts.append(record)
        if verdict.cls == "interrupted":
            return write_status(rd, State.FAILED, reason="interrupted", detail="stopped by the user or a signal",
                                lines=list(verdict.lines), attempts=attempts, exit_status=rc, child=None)
        action = failures.RECOVERY.get(verdict.cls)
        if action is None or attempt > max_retries:
            return write_status(rd, State.FAILED, reason=verdict.cls, detail=verdict.description,
                                lines=list(verdict.lines), attempts=attempts, exit_status=rc, child=None)
        new_params = ACTIONS[action](params)
        record["action"] = action
        record_correction(rd, attempt + 1, action, verdict.cls, params, new_params)
        log(f"  {task.name}: {verdict.cls} ({'; '.join(verdict.lines)[:120]}); retry {attempt + 1} with {action}")
        params = new_params
    raise AssertionError("unreachable")


def keep_or_clear_checkpoints(rd, kind, params) -> dict | None:
    """Before an attempt: the checkpoint it goes on from (``kind.resume``), the screen of the attempt before kept
    beside it as the next ``stdout.part<n>.txt`` (its loop times are part of the run's cost); or, with none to go on
    from, no checkpoint and no earlier part left (the attempt starts afresh)."""
    checkpoint = kind.resume(rd, params) if kind.resume is not None else None
    if checkpoint:
        n = len(integrity.screen_parts(rd)) + 1
        os.replace(rd / integrity.SCREEN, rd / integrity.SCREEN_PART.format(n))
        return checkpoint
    for name in kind.checkpoints:
        remove_file(rd / name)
    for part in integrity.screen_parts(rd):
        remove_file(part)
    return None


def summary_cls(exc: Exception) -> str:
    text = str(exc)
    return "blow-up" if "blow-up" in text else "postprocess"
