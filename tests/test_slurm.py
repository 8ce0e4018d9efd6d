"""Batch submission against a real single-node Slurm started (and stopped) by this test set-up."""

import json
import math
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from conftest import REPO, campaign_cli, needs_liggghts

HERE = Path(__file__).resolve().parent
have_slurm = all(shutil.which(x) for x in ("sbatch", "slurmctld", "slurmd", "munged"))
pytestmark = [pytest.mark.slurm,
              pytest.mark.skipif(not have_slurm, reason="Slurm is not installed (./setup.sh test installs it)")]


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    prefix = tmp_path_factory.mktemp("slurm")
    up = subprocess.run([str(HERE / "slurm" / "cluster.sh"), "up", str(prefix)], capture_output=True, text=True,
                        timeout=120)
    assert up.returncode == 0, up.stderr
    conf = up.stdout.strip().split("=", 1)[1]
    os.environ["SLURM_CONF"] = conf
    yield {"SLURM_CONF": conf}
    subprocess.run(["scancel", "-u", "root"], capture_output=True)
    subprocess.run([str(HERE / "slurm" / "cluster.sh"), "down", str(prefix)], capture_output=True, timeout=60)
    os.environ.pop("SLURM_CONF", None)


def spec_copy(tmp_path: Path, name: str, ranks: int = 2, dt_fraction: float | None = None,
              r_over_d: float | None = None) -> Path:
    """The tiny campaign; a small ``dt_fraction`` (and finer grains) make its bed run long enough to be
    interrupted."""
    folder = tmp_path / name
    (folder / "runs").mkdir(parents=True)
    text = (REPO / "campaigns" / "tiny.toml").read_text() + f"\n[run]\nranks_per_run = {ranks}\n"
    if dt_fraction or r_over_d:
        text += "[scene]\n" + (f"dt_fraction = {dt_fraction}\n" if dt_fraction else "") \
            + (f"r_over_d = {r_over_d}\n" if r_over_d else "")
    (folder / "tiny.toml").write_text(text)
    return folder / "tiny.toml"


def wait_states(spec, env, want, timeout=240):
    end = time.time() + timeout
    rep = None
    while time.time() < end:
        rep = json.loads(campaign_cli("status", spec, "--json", env=env, check=True).stdout)
        if want(rep["counts"]):
            return rep
        time.sleep(1.0)
    raise AssertionError(f"timed out; last status {rep and rep['counts']}")


def squeue_lines(env):
    return subprocess.run(["squeue", "-h"], capture_output=True, text=True, env={**os.environ, **env}).stdout.split("\n")


@needs_liggghts
def test_pretend_prints_scripts_and_commands_and_submits_nothing(slurm, tmp_path):
    spec = spec_copy(tmp_path, "p")
    p = campaign_cli("submit", spec, "--scheduler", "slurm", "--pretend", "--throttle", "2", "--partition", "debug",
                     env=slurm, check=True)
    assert "#SBATCH --array=0-0%2" in p.stdout and "#SBATCH --array=0-2%2" in p.stdout
    assert "# submit: sbatch --parsable" in p.stdout and "--dependency=afterok:BEDS_0" in p.stdout
    assert "exec-run" in p.stdout and "#SBATCH --ntasks=2" in p.stdout
    assert [ln for ln in squeue_lines(slurm) if ln.strip()] == []
    assert not (spec.parent / "runs" / "tiny").exists()
    for sched, word in (("pbs", "#PBS -J 0-2%2"), ("lsf", '#BSUB -J "tiny-impacts[1-3]%2"')):
        p = campaign_cli("submit", spec, "--scheduler", sched, "--pretend", "--throttle", "2", env=slurm, check=True)
        assert word in p.stdout


def quantities(spec, env):
    import pandas as pd

    out = spec.parent / "q.csv"
    campaign_cli("results", spec, "--csv", out, env=env, check=True)
    return pd.read_csv(out).sort_values("v_c").reset_index(drop=True)


@needs_liggghts
def test_slurm_campaign_equals_the_local_executor(slurm, tmp_path):
    local = spec_copy(tmp_path, "local")
    campaign_cli("run", local, "-j", "1", env=slurm, check=True)
    batch = spec_copy(tmp_path, "batch")
    p = campaign_cli("submit", batch, "--throttle", "2", "--time", "00:10:00", env=slurm, check=True)
    assert "submitted beds" in p.stdout and "submitted impacts-of-bed-" in p.stdout
    # idempotent: a second submit while queued submits nothing
    again = campaign_cli("submit", batch, env=slurm, check=True)
    assert "nothing to submit" in again.stdout
    wait_states(batch, slurm, lambda c: c.get("done", 0) == 4)
    cdir = batch.parent / "runs" / "tiny"
    for d in cdir.glob("*-*"):
        rec = json.loads((d / "batch.json").read_text())
        st = json.loads((d / "status.json").read_text())
        assert st["job_id"] == rec["job_id"] and st["ranks"] == 2
        assert (d / "batch.out").exists() and (d / "batch.err").exists()
    a, b = quantities(local, slurm), quantities(batch, slurm)
    assert list(a["run"]) == list(b["run"])  # the same run identities
    for col in ("d", "t_c", "a_peak", "a_stop", "v_c_measured"):
        # same decks, same 2-rank decomposition: LIGGGHTS is deterministic here, so equal to 1e-12
        assert all(math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-15) for x, y in zip(a[col], b[col])), col
    assert not (cdir / "results.h5").exists()  # reading wrote nothing; the HDF5 is gathered on request
    campaign_cli("results", batch, "--h5", cdir / "results.h5", env=slurm, check=True)
    import h5py

    with h5py.File(cdir / "results.h5") as h5:
        assert len(h5["runs"]) == 3 and all("F" in g for g in h5["runs"].values())


@needs_liggghts
def test_cancelled_and_killed_jobs_show_and_are_resubmitted(slurm, tmp_path):
    spec = spec_copy(tmp_path, "cancel", ranks=1)
    campaign_cli("submit", spec, "--time", "00:10:00", env=slurm, check=True)
    cdir = spec.parent / "runs" / "tiny"
    # kill the bed's job while it runs; its impacts, waiting on it, are then cancelled by the user
    bed = next(cdir.glob("bed-*"))
    end = time.time() + 60
    while time.time() < end:
        st = json.loads((bed / "status.json").read_text()) if (bed / "status.json").exists() else {}
        if st.get("state") == "running" and st.get("child"):
            break
        time.sleep(0.05)
    job = json.loads((bed / "batch.json").read_text())["job_id"]
    subprocess.run(["scancel", "--signal=KILL", "--full", job], check=True, env={**os.environ, **slurm})
    campaign_cli("cancel", spec, env=slurm, check=True)
    rep = wait_states(spec, slurm, lambda c: c.get("queued", 0) == 0 and c.get("running", 0) == 0, timeout=60)
    states = {r["kind"]: r["state"] for r in rep["runs"]}
    assert states["bed"] == "killed", rep
    assert {r["state"] for r in rep["runs"] if r["kind"] == "impact"} == {"cancelled"}
    text = campaign_cli("status", spec, env=slurm, check=True).stdout
    assert "killed" in text and "cancelled" in text and "--retry-failed" in text
    assert "nothing to submit" in campaign_cli("submit", spec, env=slurm, check=True).stdout
    campaign_cli("submit", spec, "--retry-failed", "--time", "00:10:00", env=slurm, check=True)
    wait_states(spec, slurm, lambda c: c.get("done", 0) == 4)


def _wait_running(run_dir: Path, timeout: float = 120) -> str:
    """Wait until a submitted run's LIGGGHTS runs; its job id."""
    end = time.time() + timeout
    while time.time() < end:
        st = json.loads((run_dir / "status.json").read_text()) if (run_dir / "status.json").exists() else {}
        if st.get("state") == "running" and st.get("child"):
            return json.loads((run_dir / "batch.json").read_text())["job_id"]
        time.sleep(0.1)
    raise AssertionError(f"{run_dir.name} never started")


def _bed_states_seen(spec, env, until, timeout=400):
    """Poll status until ``until(counts)``; every state the bed was seen in, in order."""
    seen, end = [], time.time() + timeout
    while time.time() < end:
        rep = json.loads(campaign_cli("status", spec, "--json", env=env, check=True).stdout)
        bed = next(r for r in rep["runs"] if r["kind"] == "bed")
        if not seen or seen[-1] != bed["state"]:
            seen.append(bed["state"])
        if until(rep["counts"]):
            return seen, rep
        time.sleep(0.5)
    job = json.loads((Path(bed["dir"]) / "batch.json").read_text())["job_id"]
    show = subprocess.run(["scontrol", "show", "job", job], capture_output=True, text=True, env={**os.environ, **env})
    raise AssertionError(f"timed out; bed states seen {seen}; scheduler: {show.stdout.strip() or show.stderr.strip()}")


@needs_liggghts
def test_a_requeued_job_restarts_its_run_cleanly(slurm, tmp_path):
    """scontrol requeue (what preemption with PreemptMode=REQUEUE does): SIGTERM, LIGGGHTS stopped,
    the run left unfinished (never done), the job queued again, then run from a clean folder.  (Slurm
    holds a requeued job for the credential lifetime, cred_expire = 10 s in tests/slurm/cluster.sh.)"""
    spec = spec_copy(tmp_path, "requeue", ranks=1, dt_fraction=0.06)  # a bed of ~40 s
    campaign_cli("submit", spec, "--time", "00:10:00", env=slurm, check=True)
    bed = next((spec.parent / "runs" / "tiny").glob("bed-*"))
    job = _wait_running(bed)
    subprocess.run(["scontrol", "requeue", job], check=True, env={**os.environ, **slurm})
    seen, _ = _bed_states_seen(spec, slurm, lambda c: True, timeout=5)
    more, rep = _bed_states_seen(spec, slurm, lambda c: c.get("done", 0) == 4)
    seen += more
    assert seen.index("done") == len(seen) - 1 and "queued" in seen[:seen.index("done")], seen
    out, err = (bed / "batch.out").read_text(), (bed / "batch.err").read_text()
    assert out.count("== ") == 2 and "restart 1" in out, out  # both attempts logged, the first not erased
    assert "SIGTERM received" in err
    q = quantities(spec, slurm)
    assert len(q) == 3 and q["d"].map(math.isfinite).all()


@needs_liggghts
def test_a_job_past_its_time_limit_is_a_timeout_and_resubmitted(slurm, tmp_path):
    spec = spec_copy(tmp_path, "timeout", ranks=1, dt_fraction=0.011, r_over_d=3.0)  # a bed of several minutes
    campaign_cli("submit", spec, "--time", "00:01:00", env=slurm, check=True)
    bed = next((spec.parent / "runs" / "tiny").glob("bed-*"))
    _wait_running(bed)
    seen, rep = _bed_states_seen(spec, slurm, lambda c: c.get("timeout", 0) == 1, timeout=240)
    assert "done" not in seen
    text = campaign_cli("status", spec, env=slurm, check=True).stdout
    assert "timeout" in text and "wall-time limit" in text and "--retry-failed" in text
    p = campaign_cli("submit", spec, "--retry-failed", "--pretend", env=slurm, check=True)
    assert str(bed) in p.stdout  # the timed-out bed is resubmitted (with a longer --time)
    campaign_cli("cancel", spec, env=slurm, check=True)


@needs_liggghts
def test_a_lost_node_requeues_the_job_and_the_run_completes(slurm, tmp_path):
    """slurmd stopped and the node marked down while a job runs (NODE_FAIL): requeued, not done, and
    completed once the node is back."""
    spec = spec_copy(tmp_path, "node", ranks=1, dt_fraction=0.06)  # a bed of ~40 s
    campaign_cli("submit", spec, "--time", "00:10:00", env=slurm, check=True)
    bed = next((spec.parent / "runs" / "tiny").glob("bed-*"))
    job = _wait_running(bed)
    prefix = Path(slurm["SLURM_CONF"]).parent.parent
    cluster = [str(HERE / "slurm" / "cluster.sh")]
    try:
        subprocess.run(cluster + ["node-down", str(prefix)], check=True, env={**os.environ, **slurm}, timeout=60)
        seen, _ = _bed_states_seen(spec, slurm, lambda c: True, timeout=5)
        restarts = subprocess.run(["scontrol", "show", "job", job], capture_output=True, text=True,
                                  env={**os.environ, **slurm}).stdout
        assert "Restarts=1" in restarts, restarts
        time.sleep(5)  # an outage, not a blink: the node comes back after its old job step has gone
    finally:
        subprocess.run(cluster + ["node-up", str(prefix)], check=True, env={**os.environ, **slurm}, timeout=60)
    more, rep = _bed_states_seen(spec, slurm, lambda c: c.get("done", 0) == 4)
    seen += more
    assert "done" not in seen[:-1] and seen[-1] == "done", seen
    assert (bed / "batch.out").read_text().count("== ") >= 2
