"""Run folders on disk: identity, atomic writes, status, the campaign lock.

A run's identity is the SHA-256 of its resolved parameters, its rendered files
(so the template text) and the LIGGGHTS version.  Its folder
``runs/<campaign>/<kind>-<hash12>/`` describes itself:

    params.json   kind, id, parameters, LIGGGHTS version, template names
    status.json   state (running / done / failed), reason, log lines, attempts
    in.*          the rendered deck(s), written before the run starts
    log.liggghts, stdout.txt, history.txt, result.json, ...

State is read from disk, never kept in memory between calls.  Every file the
tool writes goes through ``atomic_write`` (temporary file, fsync, rename), so a
kill at any instant leaves either the old or the new file, never a torn one.
``done`` is written last, after every output; a done run is never touched again.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import socket
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from .errors import ReadError, SetupError

STATES = ("running", "done", "failed")


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_hash(kind: str, params: dict, files: dict[str, str], liggghts_version: str) -> str:
    h = hashlib.sha256()
    h.update(canonical_json({"kind": kind, "params": params, "liggghts": liggghts_version}).encode())
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    return h.hexdigest()


def render_files(params) -> dict[str, str]:
    from .render import render_bed, render_impact, render_pile

    return {"bed": render_bed, "impact": render_impact, "pile": render_pile}[params.kind](params)


def run_identity(params, liggghts_version: str) -> tuple[str, dict[str, str]]:
    """(full hash, rendered files) of a BedParams or ImpactParams."""
    files = render_files(params)
    return run_hash(params.kind, params.to_dict(), files, liggghts_version), files


def run_dir_name(params, liggghts_version: str) -> str:
    digest, _ = run_identity(params, liggghts_version)
    return f"{params.kind}-{digest[:12]}"


# ---------------------------------------------------------------- atomic files

def atomic_write(path: Path, data, mode: int = 0o644) -> None:
    """Write text or bytes to ``path`` atomically (tmp in the same folder, fsync, rename)."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_json(path: Path, obj) -> None:
    atomic_write(path, json.dumps(obj, indent=1, sort_keys=True, allow_nan=False) + "\n")


def read_json(path: Path):
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise ReadError(path, f"unreadable JSON: {exc}") from None


# ---------------------------------------------------------------- run folders

def read_status(run_dir: Path) -> dict | None:
    try:
        return read_json(Path(run_dir) / "status.json")
    except ReadError:
        return {"state": "failed", "reason": "corrupt-status", "detail": "status.json unreadable"}


def write_status(run_dir: Path, state: str, **fields) -> dict:
    assert state in STATES, state
    old = read_status(run_dir) or {}
    status = dict(old)
    status.update(fields)
    status["state"] = state
    status["updated"] = time.time()
    status["host"] = socket.gethostname()
    write_json(Path(run_dir) / "status.json", status)
    return status


def is_done(run_dir: Path) -> bool:
    st = read_status(run_dir)
    return bool(st) and st.get("state") == "done"


def pid_alive(pid: int | None, host: str | None) -> bool:
    if not pid or (host and host != socket.gethostname()):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def effective_state(run_dir: Path) -> str:
    """pending (never started), running (a live process owns it), done, failed or interrupted."""
    st = read_status(run_dir)
    if not st:
        return "pending"
    state = st.get("state")
    if state == "running":
        return "running" if pid_alive(st.get("runner_pid"), st.get("host")) else "interrupted"
    return state


def prepare_run_dir(campaign_dir: Path, name: str, params, files: dict[str, str], meta: dict) -> Path:
    """Create a run folder with params.json and its rendered files (unless it is done)."""
    run_dir = Path(campaign_dir) / name
    run_dir.mkdir(parents=True, exist_ok=True)
    if is_done(run_dir):
        return run_dir
    for fname, text in files.items():
        atomic_write(run_dir / fname, text)
    write_json(run_dir / "params.json", {"kind": params.kind, "id": name, "params": params.to_dict(), **meta})
    return run_dir


@contextmanager
def run_lock(run_dir: Path):
    """Exclusive lock of one run folder, so no two processes (local or batch) run it at once.

    Yields True when acquired, False when another process holds it.
    """
    fh = open(Path(run_dir) / ".run.lock", "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            yield False
            return
        yield True
    finally:
        fh.close()


# ---------------------------------------------------------------- the campaign lock

@contextmanager
def campaign_lock(campaign_dir: Path, wait: bool = False):
    """Exclusive lock of one campaign folder; a second holder waits or is refused."""
    campaign_dir = Path(campaign_dir)
    campaign_dir.mkdir(parents=True, exist_ok=True)
    path = campaign_dir / ".lock"
    fh = open(path, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            raise SetupError(f"campaign {campaign_dir} is locked by {holder}: a campaign run is already active "
                             "(wait for it, or use --wait)") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}")
        fh.flush()
        yield
    finally:
        fh.close()
