"""Signals to the processes a run starts: only to what ``campaign.rundir.pids`` proves the run's own."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import NamedTuple

from ..rundir.integrity import CPU_LINE
from ..rundir.pids import TOKEN_VAR, new_token, owns, record, session_members, valid_pid
from ..rundir.store import read_status

__all__ = ["TOKEN_VAR", "new_token", "record", "kill_group", "kill_recorded"]


def kill_group(pid: int) -> None:
    """SIGKILL the session ``pid`` leads, group and all (mpirun puts its ranks in process groups of their own),
    of a child this process started itself with ``setsid`` and has not reaped yet (so its pid cannot have been
    given to another process)."""
    if not valid_pid(pid):
        return
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    for member in session_members(pid):
        if member > 1 and member != os.getpid():
            try:
                os.kill(member, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def kill_recorded(rec, token: str | None = None) -> bool:
    """SIGKILL the process group of ``rec`` if, and only if, ``owns`` proves it the run's; True if signalled."""
    if not owns(rec, token):
        return False
    kill_group(rec["pid"])
    return True


def _set_pdeathsig():
    """Child dies with its runner thread's process (kill -9 of the campaign leaves no orphan)."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass
    os.setsid()


def reap_stale(run_dir: Path) -> bool:
    """An interrupted run whose LIGGGHTS survived its runner: kill that process group, only if /proc proves it
    the run's own (``process.owns``: start time, boot, the run's token in its environment, its own session).
    True if a group was signalled."""
    st = read_status(run_dir) or {}
    return kill_recorded(st.get("child"))


def _progress_size(run_dir: Path) -> int:
    total = 0
    for name in ("stdout.txt", "log.liggghts", "history.txt"):
        try:
            total += (run_dir / name).stat().st_size
        except FileNotFoundError:
            pass
    return total


# A run is starved, not hung, while one of its processes is runnable or stopped (state R or T: waiting for a core,
# or suspended, e.g. by `scontrol suspend` or a nice-19 neighbour's fair share) yet the group got under this share
# of one core.  Measured: a demo run at nice 19 beside two nice-0 runs on 2 cores got ~2 % of a core, its log
# stood still for 600 s, and it was killed as a hang and retried.
STARVED_CPU_SHARE = 0.25


_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def group_sample(pgid: int) -> tuple[float, bool]:
    """(CPU seconds of the processes of process group ``pgid``, whether any of them is runnable or stopped), from
    /proc; (0, False) where /proc cannot tell."""
    cpu, waiting = 0.0, False
    try:
        pids = [d for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        return 0.0, False
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()  # after "pid (comm) ": state ppid pgrp ... utime stime
        if len(fields) < 13 or int(fields[2]) != pgid:
            continue
        cpu += (int(fields[11]) + int(fields[12])) / _CLK_TCK
        waiting = waiting or fields[0] in ("R", "T", "t")
    return cpu, waiting


def stall_advance(dt: float, d_cpu: float, waiting: bool) -> float:
    """How much of ``dt`` seconds without log progress counts toward a hang: all of it, unless the run was starved
    (a process runnable or stopped, and the group given under ``STARVED_CPU_SHARE`` of a core): then none."""
    return 0.0 if waiting and d_cpu < STARVED_CPU_SHARE * dt else dt


class Launched(NamedTuple):
    """What ``launch`` saw of a run: its exit status, the class the runner found (a hang, an interrupt) or None, its
    wall seconds, and the CPU seconds (user + system) of the process it started and every descendant that process
    reaped (mpirun reaps its ranks): the cores the run was given, which a loaded machine makes fewer than its wall
    time x ranks."""
    rc: int | None
    runner_cls: str | None
    wall: float
    cpu: float


def reap(proc: subprocess.Popen, timeout: float | None = None) -> tuple[int, float] | None:
    """Wait up to ``timeout`` seconds (None: until it ends) for ``proc`` to end and reap it with ``wait4``: (its exit
    status as ``Popen.returncode`` gives it, its CPU seconds with its reaped descendants'), or None if it still
    runs.  The Popen is told its status, so that it never waits for a pid that is no longer its own."""
    end = None if timeout is None else time.monotonic() + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, 0 if end is None else os.WNOHANG)
        if pid == proc.pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return proc.returncode, usage.ru_utime + usage.ru_stime
        if time.monotonic() >= end:
            return None
        time.sleep(min(0.05, max(0.0, end - time.monotonic())))


def _ended(out, ended: tuple[int, float], runner_cls: str | None, t0: float) -> Launched:
    """The ``Launched`` of a run that has ended and been reaped, its CPU seconds written as the screen's last line."""
    rc, cpu = ended
    out.write(("\n" + CPU_LINE.format(cpu) + "\n").encode())
    out.flush()
    return Launched(rc, runner_cls, time.time() - t0, cpu)


def launch(cmd: list[str], run_dir: Path, hang_timeout: float, stop: threading.Event, on_start=None,
           env: dict | None = None):
    """Run ``cmd`` in ``run_dir`` (with ``env`` added to the environment); returns a ``Launched``: exit status,
    runner-found class or None, wall time, and the CPU seconds the run's processes were given (``reap``).  A hang is
    ``hang_timeout`` seconds without log progress, counted only while the run is given the CPU (``stall_advance``).
    ``on_start(pid)`` is called once the process exists."""
    t0 = time.time()
    with open(run_dir / "stdout.txt", "wb") as out:
        try:
            proc = subprocess.Popen(cmd, cwd=run_dir, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, preexec_fn=_set_pdeathsig,
                                    env={**os.environ, **(env or {})})
        except FileNotFoundError:
            return Launched(None, "missing-binary", 0.0, 0.0)
        if on_start:
            on_start(proc.pid)
        last_size, stalled = -1, 0.0
        last_t, last_cpu = time.time(), None  # the group's CPU is read only while the log stands still
        while True:
            ended = reap(proc, timeout=1.0)
            if ended is not None:
                # a signal to the whole job (a scheduler's SIGTERM) may reach LIGGGHTS before the stop is seen
                return _ended(out, ended, "interrupted" if stop.is_set() else None, t0)
            if stop.is_set():
                kill_group(proc.pid)
                return _ended(out, reap(proc), "interrupted", t0)
            size, now = _progress_size(run_dir), time.time()
            if size != last_size:
                last_size, stalled, last_cpu = size, 0.0, None
            else:
                cpu, waiting = group_sample(proc.pid)
                stalled += now - last_t if last_cpu is None else stall_advance(now - last_t, cpu - last_cpu, waiting)
                last_cpu = cpu
            last_t = now
            if stalled > hang_timeout:
                kill_group(proc.pid)
                return _ended(out, reap(proc), "hang", t0)
