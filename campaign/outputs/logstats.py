"""Cost of a finished LIGGGHTS run, read from its screen output: steps, atoms, core-seconds."""

from __future__ import annotations

import re
from pathlib import Path

from ..rundir.integrity import CPU_RE, SCREEN, screen_parts

LOOP_RE = re.compile(r"^Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.MULTILINE)


def loop_stats(text: str) -> dict:
    """Sum of every 'Loop time' line of one screen: wall seconds in runs, the loops' core-seconds (wall x ranks),
    steps, particle-steps; and the cores the run was given: ``cpu_seconds`` from the runner's CPU line (nan where
    the screen has none: a runner killed before it ended, or one older than the line), and ``core_seconds``, the
    loops' core-seconds or, where less, that CPU (a loaded machine, oversubscribed or pausing the run, stretches
    the loops' wall time, not their work)."""
    wall = core = steps = psteps = 0.0
    for m in LOOP_RE.finditer(text):
        t, procs, n, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))
        wall += t
        core += t * procs
        steps += n
        psteps += n * atoms
    cpu = [float(m.group(1)) for m in CPU_RE.finditer(text)]
    cpu_s = sum(cpu) if cpu else float("nan")
    given = min(core, cpu_s) if cpu else core
    return {"loop_wall": wall, "loop_core_seconds": core, "cpu_seconds": cpu_s, "core_seconds": given,
            "steps": int(steps), "particle_steps": psteps,
            "particle_steps_per_core_second": psteps / given if given > 0 else float("nan")}


def run_stats(run_dir: Path) -> dict:
    """``loop_stats`` of a run's screen and of the screens of the attempts it went on from (all the work it cost),
    each screen's cores taken alone (one without a CPU line counts its loops' core-seconds)."""
    parts = []
    for path in (*screen_parts(run_dir), Path(run_dir) / SCREEN):
        try:
            parts.append(loop_stats(path.read_text(errors="replace")))
        except FileNotFoundError:
            pass
    if not parts:
        return loop_stats("")
    out = {k: sum(p[k] for p in parts) for k in ("loop_wall", "loop_core_seconds", "core_seconds", "steps",
                                                  "particle_steps")}
    cpu = [p["cpu_seconds"] for p in parts]
    out["cpu_seconds"] = sum(cpu) if all(c == c for c in cpu) else float("nan")
    out["particle_steps_per_core_second"] = (out["particle_steps"] / out["core_seconds"] if out["core_seconds"] > 0
                                             else float("nan"))
    return out
