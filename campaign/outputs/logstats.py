"""Cost of a finished LIGGGHTS run, read from its screen output: steps, atoms, core-seconds."""

from __future__ import annotations

import re
from pathlib import Path

from ..rundir.integrity import SCREEN, screen_parts

LOOP_RE = re.compile(r"^Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.MULTILINE)


def loop_stats(text: str) -> dict:
    """Sum of every 'Loop time' line: wall seconds in runs, core-seconds, steps, particle-steps."""
    wall = core = steps = psteps = 0.0
    for m in LOOP_RE.finditer(text):
        t, procs, n, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))
        wall += t
        core += t * procs
        steps += n
        psteps += n * atoms
    return {"loop_wall": wall, "core_seconds": core, "steps": int(steps), "particle_steps": psteps,
            "particle_steps_per_core_second": psteps / core if core > 0 else float("nan")}


def run_stats(run_dir: Path) -> dict:
    """``loop_stats`` of a run's screen and of the screens of the attempts it went on from (all the work it cost)."""
    texts = []
    for path in (*screen_parts(run_dir), Path(run_dir) / SCREEN):
        try:
            texts.append(path.read_text(errors="replace"))
        except FileNotFoundError:
            pass
    return loop_stats("\n".join(texts))
