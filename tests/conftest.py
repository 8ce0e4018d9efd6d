import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"


@pytest.fixture(autouse=True, scope="session")
def _headless_caches(tmp_path_factory):
    """Mesa, matplotlib and VTK caches in a temporary folder; EGL for off-screen VTK."""
    cache = tmp_path_factory.mktemp("cache")
    for var in ("XDG_CACHE_HOME", "MPLCONFIGDIR", "MESA_SHADER_CACHE_DIR"):
        os.environ.setdefault(var, str(cache))
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    yield


def have_liggghts() -> bool:
    return shutil.which(os.environ.get("CAMPAIGN_LIGGGHTS", "liggghts")) is not None


needs_liggghts = pytest.mark.skipif(not have_liggghts(), reason="LIGGGHTS is not installed (./setup.sh test installs it)")


def campaign_cli(*args, cwd=None, env=None, timeout=600, check=False):
    """Run the CLI in a subprocess, as a user would."""
    exe = Path(sys.executable).parent / "campaign"
    cmd = [str(exe), *map(str, args)] if exe.exists() else [sys.executable, "-m", "campaign.cli", *map(str, args)]
    full_env = dict(os.environ)
    full_env.update(env or {})
    proc = subprocess.run(cmd, cwd=cwd, env=full_env, capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"{cmd} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def tiny_spec(tmp_path):
    """A copy of campaigns/tiny.toml in a temporary project with its own runs/ folder."""
    (tmp_path / "runs").mkdir()
    dst = tmp_path / "tiny.toml"
    shutil.copy(REPO / "campaigns" / "tiny.toml", dst)
    return dst
