"""Failure classes: a table of known LIGGGHTS messages and what the runner does about each.

``classify`` reads a finished process (exit status, its screen output and log)
and returns a Verdict: ok, or the failure class with the lines that show it.
The table is ordered: the first matching pattern names the class.  Recoverable
classes are retried a bounded number of times by the runner with the logged
change in ``RECOVERY`` (custodian-style small actions).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..rundir.integrity import screen_lines


@dataclass(frozen=True)
class Known:
    cls: str
    pattern: str
    fatal: bool  # the run's output cannot be trusted
    description: str

    def regex(self):
        return re.compile(self.pattern, re.MULTILINE)


# Ordered: specific first, the generic ERROR last.
TABLE: tuple[Known, ...] = (
    Known("disk-full", r"No space left on device|Disk quota exceeded|ENOSPC", True,
          "the file system is full: free space, then rerun (not retried automatically)"),
    Known("lost-atoms", r"^ERROR.*Lost atoms", True,
          "atoms left the domain: usually a blow-up from too large a step; retried with half the step"),
    Known("blow-up", r"^CAMPAIGN blow-up|time step way too large", True,
          "velocities or energy beyond bounds; retried with half the step"),
    Known("mesh-outside", r"^ERROR.*(mesh|Mesh).*(outside|leave|domain)", True,
          "the impactor mesh left the simulation box"),
    Known("not-settled", r"^CAMPAIGN not-settled", True,
          "the bed did not reach the kinetic-energy threshold in time; retried with twice the time"),
    Known("insertion-short", r"Less insertions than requested|INSERTION SHORT", True,
          "fewer grains inserted than requested: the insertion region is too small"),
    Known("illegal-variable", r"^ERROR.*Substitution for illegal variable", True,
          "a deck used an undefined variable (a template bug)"),
    Known("unknown-command", r"^ERROR.*Unknown command", True,
          "LIGGGHTS does not know a command of the deck (a template bug, or a different LIGGGHTS build)"),
    Known("error", r"^ERROR.*", True, "LIGGGHTS stopped with an ERROR"),
    Known("crash", r"Signal: Segmentation fault|Signal: Aborted|Signal: Bus error|Signal: Floating point", True,
          "LIGGGHTS crashed (segmentation fault, abort, bus or floating-point error)"),
    Known("mpi-abort", r"MPI_ABORT was invoked|mpirun noticed that process", True,
          "an MPI rank aborted (its message may be above)"),
)

# Warnings that do not fail a run but are recorded in its status and checks.
WARNINGS: tuple[Known, ...] = (
    Known("timestep-rayleigh", r"WARNING: time-step is\s+([\d.]+) % of rayleigh time", False,
          "the step exceeded the warning fraction of the Rayleigh time"),
    Known("timestep-hertz", r"WARNING: time-step is\s+([\d.]+) % of hertz time", False,
          "the step exceeded the warning fraction of the Hertz time"),
    Known("skin-too-small", r"WARNING: time step too large or skin too small", False,
          "grains may travel further than the skin in one step"),
    Known("dangerous-builds", r"Dangerous builds = [1-9]", False, "neighbor lists were rebuilt too late"),
)

# Classes the runner retries, and the change it makes to the deck for the next attempt.
RECOVERY: dict[str, str] = {
    "lost-atoms": "halve-timestep",
    "blow-up": "halve-timestep",
    "not-settled": "double-settle-time",
    "hang": "retry",
    "killed": "retry",
}

# Classes that are not LIGGGHTS' messages but found by the runner itself.
RUNNER_CLASSES = {
    "missing-binary": "the LIGGGHTS (or MPI) binary was not found",
    "hang": "no progress in the log for longer than run.hang_timeout: killed",
    "killed": "the process was killed by a signal",
    "crash": "LIGGGHTS crashed (segmentation fault, abort, bus or floating-point error)",
    "exit-status": "non-zero exit status without a known message",
    "missing-output": "the run ended without writing its expected output",
    "postprocess": "the output could not be reduced to derived quantities",
    "bed-failed": "the bed this impact needs failed",
}


CRASH_SIGNALS = {11: "SIGSEGV", 6: "SIGABRT", 7: "SIGBUS", 8: "SIGFPE"}


@dataclass(frozen=True)
class Verdict:
    ok: bool
    cls: str | None = None
    description: str = ""
    lines: tuple[str, ...] = ()
    warnings: tuple[str, ...] = field(default_factory=tuple)


def _lines(text: str, rx, limit: int = 5) -> list[str]:
    out = []
    for m in rx.finditer(text):
        start = text.rfind("\n", 0, m.start()) + 1
        end = text.find("\n", m.end())
        line = text[start:end if end >= 0 else None].strip()
        if line not in out:
            out.append(line)
        if len(out) >= limit:
            break
    return out


def scan_warnings(text: str) -> list[str]:
    found = []
    for w in WARNINGS:
        for line in _lines(text, w.regex(), limit=2):
            found.append(f"{w.cls}: {line}")
    return found


def classify(exit_status: int | None, screen: str, log: str, outputs_present: bool) -> Verdict:
    """Name what went wrong in a finished LIGGGHTS process, or say it went right."""
    text = screen + "\n" + log
    warnings = tuple(scan_warnings(text))
    for known in TABLE:
        lines = _lines(text, known.regex())
        if lines:
            return Verdict(False, known.cls, known.description, tuple(lines), warnings)
    if exit_status is not None and exit_status < 0:
        sig = -exit_status
        if sig in CRASH_SIGNALS:
            return Verdict(False, "crash", RUNNER_CLASSES["crash"], (f"signal {sig} ({CRASH_SIGNALS[sig]})",), warnings)
        return Verdict(False, "killed", RUNNER_CLASSES["killed"], (f"signal {sig}",), warnings)
    if exit_status in (139, 134, 135, 136):  # a shell or launcher reporting 128 + a crash signal
        sig = exit_status - 128
        return Verdict(False, "crash", RUNNER_CLASSES["crash"], (f"exit {exit_status}: signal {sig} ({CRASH_SIGNALS[sig]})",), warnings)
    if exit_status not in (0, None):
        tail = tuple(screen_lines(screen)[-5:])
        return Verdict(False, "exit-status", RUNNER_CLASSES["exit-status"], tail, warnings)
    if not outputs_present:
        return Verdict(False, "missing-output", RUNNER_CLASSES["missing-output"], (), warnings)
    return Verdict(True, None, "", (), warnings)
