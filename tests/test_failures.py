from pathlib import Path

from campaign.run.failures import RECOVERY, classify, scan_warnings

LOGS = Path(__file__).resolve().parent / "fixtures" / "logs"


def read(name):
    return (LOGS / name).read_text()


def test_real_bad_command():
    v = classify(1, read("bad_command.stdout"), "", False)
    assert not v.ok and v.cls == "unknown-command"
    assert "frobnicate" in v.lines[0]


def test_real_lost_atoms_after_a_huge_step():
    v = classify(1, read("lost_atoms.stdout"), "", False)
    assert not v.ok and v.cls == "lost-atoms" and "Lost atoms" in v.lines[0]
    assert RECOVERY[v.cls] == "halve-timestep"
    assert any(w.startswith("timestep-rayleigh") for w in v.warnings)
    assert any(w.startswith("skin-too-small") for w in v.warnings)


def test_real_mpi_error_text_is_kept_by_line_buffering():
    v = classify(1, read("illegal_variable_mpi.stdout"), "", False)
    assert v.cls == "illegal-variable"


def test_real_successful_runs():
    assert classify(0, read("bed_ok.stdout"), "", True).ok
    assert classify(0, read("impact_ok.stdout"), "", True).ok


def test_exit_status_and_missing_output_without_messages():
    assert classify(1, "some output\n", "", True).cls == "exit-status"
    assert classify(-9, "", "", False).cls == "killed"
    assert classify(0, "all fine\n", "", False).cls == "missing-output"


def test_not_settled_marker_and_disk_full():
    assert classify(0, "CAMPAIGN not-settled ke_mean 1e-3\n", "", True).cls == "not-settled"
    assert classify(1, "ERROR: Cannot open file x: No space left on device\n", "", False).cls == "disk-full"


def test_scan_warnings_on_clean_text():
    assert scan_warnings("Dangerous builds = 0\n") == []
    assert scan_warnings("Dangerous builds = 3\n")[0].startswith("dangerous-builds")


def test_a_starved_or_suspended_run_is_not_a_hang_while_a_stalled_one_is():
    from campaign.run.process import STARVED_CPU_SHARE, stall_advance

    assert stall_advance(1.0, 0.02, True) == 0.0  # runnable (or stopped), ~2 % of a core: starved, the clock stands
    assert stall_advance(1.0, 0.9, True) == 1.0  # spinning without output: counts
    assert stall_advance(1.0, 0.0, False) == 1.0  # asleep without output: counts
    assert stall_advance(2.0, STARVED_CPU_SHARE * 2.0, True) == 2.0


def test_a_run_suspended_longer_than_the_hang_timeout_completes(tmp_path):
    """SIGSTOP (a Slurm suspend, a Ctrl-Z) for 3 s under a 1.5 s hang timeout: the run goes on after SIGCONT; a
    process that sleeps without output under the same timeout is killed as a hang."""
    import os
    import signal
    import sys
    import threading
    import time

    from campaign.run.process import launch

    script = "import time\nfor i in range(30):\n    print(i, flush=True)\n    t = time.time()\n    while time.time() - t < 0.1: pass\n"

    def suspend(pid):
        def later():
            time.sleep(0.5)
            os.killpg(pid, signal.SIGSTOP)
            time.sleep(3.0)
            os.killpg(pid, signal.SIGCONT)
        threading.Thread(target=later, daemon=True).start()

    rc, cls, wall, cpu = launch([sys.executable, "-c", script], tmp_path, 1.5, threading.Event(), on_start=suspend)
    assert (rc, cls) == (0, None) and wall > 3.0
    # the CPU it was given, not the time it stood stopped, ends its screen
    assert 1.0 < cpu < wall - 2.0
    assert (tmp_path / "stdout.txt").read_text().splitlines()[-1] == f"CAMPAIGN cpu {cpu:.3f} s"
    rc, cls, wall, _ = launch([sys.executable, "-c", "import time; print('x', flush=True); time.sleep(30)"], tmp_path, 1.5,
                           threading.Event())
    assert cls == "hang" and wall < 10


def test_a_run_s_cpu_counts_the_processes_it_started_and_reaped(tmp_path):
    """The CPU of a launcher's children counts (mpirun's ranks): a parent that waits on a child busy for 1 s of
    CPU (of CPU, not of wall time: on a loaded machine it takes longer)."""
    import sys
    import threading

    from campaign.run.process import launch

    child = "import time\nwhile time.process_time() < 1.0: pass\n"
    parent = f"import subprocess, sys\nsubprocess.run([sys.executable, '-c', {child!r}], check=True)\n"
    rc, cls, wall, cpu = launch([sys.executable, "-c", parent], tmp_path, 60, threading.Event())
    assert (rc, cls) == (0, None) and 1.0 < cpu < 1.0 + wall
