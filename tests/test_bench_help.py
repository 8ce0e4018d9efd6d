"""Every bench script answers --help with its usage and runs nothing: a script whose imports broke (a name moved
out of a module it reads) fails here, not when a user reproduces a committed result."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
SCRIPTS = sorted(p.name for p in BENCH.glob("*.py") if p.name != "benchlib.py")


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_bench_script_answers_help_without_running(script, tmp_path):
    env = {**os.environ, "CAMPAIGN_RUNS": str(tmp_path / "runs")}
    out = subprocess.run([sys.executable, str(BENCH / script), "--help"], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("usage:"), out.stdout[:500]
    assert not (tmp_path / "runs").exists()  # nothing ran
