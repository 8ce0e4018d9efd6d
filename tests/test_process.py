"""A pid read from disk is signalled only when /proc proves it the run's own; a run listens on loopback only.

The pid tests run inside a PID namespace of their own (``unshare --pid --fork --mount-proc``), where a
``kill(-1)`` or a wrong process group would kill the decoys, and nothing of the host.  The listener test runs
the real LIGGGHTS with 1 and 2 MPI ranks and reads every listening socket of the run's processes from /proc.
"""

import ipaddress
import json
import os
import shutil
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from conftest import needs_liggghts

from campaign.machine import Machine
from campaign.run import process
from campaign.run.process import launch
from campaign.rundir import pids
from campaign.rundir.store import effective_state, write_status


def _unshare_pid() -> list[str] | None:
    if not shutil.which("unshare"):
        return None
    base = ["unshare", "--pid", "--fork", "--mount-proc"]
    if os.geteuid() != 0:
        base = ["unshare", "--user", "--map-root-user", "--pid", "--fork", "--mount-proc"]
    ok = subprocess.run([*base, "true"], capture_output=True).returncode == 0
    return base if ok else None


def _wait_exec(pid: int, name: bytes = b"sleep") -> None:
    """Between fork and exec a child still carries its parent's environment: wait until it runs ``name``."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            if Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].endswith(name):
                return
        except OSError:
            pass
        time.sleep(0.01)
    raise AssertionError(f"pid {pid} did not exec {name!r} within 10 s")


def test_a_process_record_proves_only_its_own_process(tmp_path):
    child = subprocess.Popen(["sleep", "30"], start_new_session=True, env={**os.environ, process.TOKEN_VAR: "t1"})
    try:
        _wait_exec(child.pid)
        rec = pids.record(child.pid, "t1")
        assert pids.alive(rec) and pids.owns(rec)
        assert not pids.owns({**rec, "token": "t2"})  # another run's token
        assert not pids.owns(rec, token="t2")
        assert not pids.alive({**rec, "start": rec["start"] + 1})  # a recycled pid: another start time
        assert not pids.alive({**rec, "boot": "another boot"})
        assert not pids.alive({**rec, "host": "elsewhere"})
        for pid in (1, 0, -1, True, "1", 2 ** 40, None):
            assert not pids.alive({**rec, "pid": pid}) and not process.kill_recorded({**rec, "pid": pid})
        assert not pids.owns({k: v for k, v in rec.items() if k != "token"})  # no token: nothing proven
    finally:
        child.kill()
        child.wait()
    assert not pids.alive(rec)
    # a process that is not a session leader is never signalled as a group, even with the right token
    plain = subprocess.Popen(["sleep", "30"], env={**os.environ, process.TOKEN_VAR: "t3"})
    try:
        _wait_exec(plain.pid)
        assert not pids.owns(pids.record(plain.pid, "t3"))
    finally:
        plain.kill()
        plain.wait()


def test_a_running_status_is_running_only_while_its_recorded_runner_lives(tmp_path):
    write_status(tmp_path, "running", runner=pids.record(os.getpid()))
    assert effective_state(tmp_path) == "running"
    write_status(tmp_path, "running", runner={**pids.record(os.getpid()), "start": 1})  # a reused pid
    assert effective_state(tmp_path) == "interrupted"
    write_status(tmp_path, "running", runner=None, runner_pid=os.getpid())  # an old status: a bare pid proves nothing
    assert effective_state(tmp_path) == "interrupted"


PID_NS_SCRIPT = textwrap.dedent(r"""
    import json, os, signal, subprocess, sys, time
    from pathlib import Path
    from campaign.run import process
    from campaign.rundir import pids
    from campaign.run.process import reap_stale
    from campaign.rundir.store import write_status

    root = Path(sys.argv[1])
    assert os.getpid() == 1, os.getpid()
    plain = subprocess.Popen(["sleep", "300"])                            # a process of the user's
    leader = subprocess.Popen(["sleep", "300"], start_new_session=True)   # a session leader: a "recycled" pid
    other = subprocess.Popen(["sleep", "300"], start_new_session=True,
                             env={**os.environ, process.TOKEN_VAR: "another-run"})
    decoys = {"plain": plain, "leader": leader, "other-run": other}
    time.sleep(0.2)
    forged = {
        "pid-1": {"child": {**pids.record(1), "token": "x"}, "child_pid": 1},
        "legacy-child_pid-1": {"child_pid": 1},
        "recycled": {"child": {**pids.record(leader.pid), "token": "mine"}},
        "recycled-no-start": {"child": {"pid": leader.pid, "host": pids.record(1)["host"], "token": "mine"}},
        "other-run": {"child": {**pids.record(other.pid), "token": "mine"}},
        "forged-start": {"child": {**pids.record(leader.pid, "another-run"), "start": 12345}},
        "group-of-plain": {"child": {**pids.record(plain.pid), "token": "x"}},
        "garbage": {"child": "1"},
    }
    signalled = {}
    for name, fields in forged.items():
        rd = root / name
        rd.mkdir()
        write_status(rd, "running", **fields)
        signalled[name] = reap_stale(rd)
    time.sleep(0.3)
    alive = {name: p.poll() is None for name, p in decoys.items()}
    # the run's own LIGGGHTS stand-in, started as the runner starts one: its group is killed
    mine = subprocess.Popen(["sh", "-c", "sleep 300 & sleep 300"], start_new_session=True,
                            env={**os.environ, process.TOKEN_VAR: "mine"})
    for _ in range(1000):  # between fork and exec the child still has this script's environment
        if f"{process.TOKEN_VAR}=mine".encode() in Path(f"/proc/{mine.pid}/environ").read_bytes().split(b"\0"):
            break
        time.sleep(0.01)
    time.sleep(0.1)
    rd = root / "own"
    rd.mkdir()
    write_status(rd, "running", child=pids.record(mine.pid, "mine"))
    own = reap_stale(rd)
    mine.wait(timeout=10)
    time.sleep(0.2)
    while True:  # this script is the namespace's init: reap the killed group's orphans, so none is a zombie
        try:
            if os.waitpid(-1, os.WNOHANG)[0] == 0:
                break
        except ChildProcessError:
            break
    group_left = pids.session_members(mine.pid)
    for p in decoys.values():
        p.kill()
    print(json.dumps({"signalled": signalled, "alive": alive, "own": own, "own_rc": mine.returncode,
                      "group_left": group_left}))
""")


def test_reap_stale_never_kills_what_it_cannot_prove_its_own_in_a_pid_namespace(tmp_path):
    base = _unshare_pid()
    if base is None:
        pytest.skip("environment: no PID namespace can be made on this machine")
    script = tmp_path / "ns.py"
    script.write_text(PID_NS_SCRIPT)
    runs = tmp_path / "runs"
    runs.mkdir()
    out = subprocess.run([*base, sys.executable, str(script), str(runs)], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)})
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["signalled"] == {name: False for name in got["signalled"]}, got
    assert got["alive"] == {"plain": True, "leader": True, "other-run": True}, got
    assert got["own"] is True and got["own_rc"] == -9 and got["group_left"] == [], got


# ---------------------------------------------------------------- listeners

LISTEN = "0A"


def _sockets(pid: int) -> set[str]:
    out = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                out.add(link[8:-1])
    except OSError:
        pass
    return out


def _hex_addr(text: str) -> ipaddress._BaseAddress:
    raw = bytes.fromhex(text)
    if len(raw) == 4:
        return ipaddress.IPv4Address(raw[::-1])
    return ipaddress.IPv6Address(b"".join(raw[k:k + 4][::-1] for k in range(0, 16, 4)))


def listeners(pid: int) -> list[tuple[str, int, tuple[str, ...]]]:
    """(address, port, interfaces of its network namespace) of every TCP socket that ``pid`` listens on."""
    inodes = _sockets(pid)
    try:
        ifaces = tuple(sorted(line.split(":")[0].strip() for line in
                              Path(f"/proc/{pid}/net/dev").read_text().splitlines()[2:] if ":" in line))
    except OSError:
        return []
    found = []
    for table in ("tcp", "tcp6"):
        try:
            rows = Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            f = row.split()
            if f[3] == LISTEN and f[9] in inodes:
                addr, port = f[1].split(":")
                found.append((str(_hex_addr(addr)), int(port, 16), ifaces))
    return found


def beyond_loopback(found) -> list:
    """Listeners that something off this host could reach: a non-loopback address, or a wildcard address in a
    namespace that has an interface besides lo."""
    out = []
    for addr, port, ifaces in found:
        ip = ipaddress.ip_address(addr)
        if ip.is_loopback or (ip.is_unspecified and set(ifaces) == {"lo"}):
            continue
        out.append((addr, port, ifaces))
    return out


def run_pids(leader: int) -> list[int]:
    """The run's processes: the session its leader leads (the runner starts it with setsid)."""
    return pids.session_members(leader)


DECK = textwrap.dedent("""
    atom_style granular
    atom_modify map array
    boundary f f f
    newton off
    communicate single vel yes
    units si
    processors {grid}
    region reg block -0.05 0.05 -0.05 0.05 0 0.1 units box
    create_box 1 reg
    neighbor 0.002 bin
    neigh_modify delay 0
    fix m1 all property/global youngsModulus peratomtype 5e6
    fix m2 all property/global poissonsRatio peratomtype 0.45
    fix m3 all property/global coefficientRestitution peratomtypepair 1 0.9
    fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
    pair_style gran model hertz tangential history
    pair_coeff * *
    timestep 1e-5
    fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
    fix zw all wall/gran model hertz tangential history primitive type 1 zplane 0.0
    fix pts all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant 0.002
    fix pdd all particledistribution/discrete 32452843 1 pts 1.0
    region ins block -0.04 0.04 -0.04 0.04 0.02 0.09 units box
    fix ins all insert/pack seed 32452867 distributiontemplate pdd insert_every once overlapcheck yes all_in yes &
        particles_in_region 1000 region ins
    fix integr all nve/sphere
    thermo 500
    run 200000
""")


@needs_liggghts
@pytest.mark.parametrize("ranks", [1, 2])
def test_a_local_run_listens_on_loopback_only(tmp_path, ranks):
    """The real LIGGGHTS started as the runner starts it, 1 and 2 ranks: every listening socket of every process
    of the run (LIGGGHTS, orted, mpirun) is on a loopback address or in a namespace that has only lo."""
    machine = Machine()
    (tmp_path / "in.t").write_text(DECK.format(grid="2 1 1" if ranks == 2 else "1 1 1"))
    cmd = machine.command("in.t", ranks)
    stop, pids, result = threading.Event(), [], {}

    def run():
        result["rc"], result["cls"], result["wall"], result["cpu"] = launch(cmd, tmp_path, 600, stop, on_start=pids.append,
                                                             env=machine.env())

    th = threading.Thread(target=run)
    th.start()
    seen, names = [], set()
    log = tmp_path / "log.liggghts"
    try:
        end = time.time() + 60
        while time.time() < end and not pids:
            time.sleep(0.05)
        assert pids, "the run never started"
        up = None  # once the log shows steps, MPI and every listener of the run are up: sample one more second
        while time.time() < end and (up is None or time.time() < up + 1.0):
            for pid in run_pids(pids[0]):
                seen += listeners(pid)
                try:
                    names.add(Path(f"/proc/{pid}/comm").read_text().strip())
                except OSError:
                    pass
            if up is None and log.exists() and "Step" in log.read_text(errors="replace"):
                up = time.time()
            time.sleep(0.1)
    finally:
        stop.set()
        th.join(60)
    assert "liggghts" in names, (names, (tmp_path / "stdout.txt").read_text()[-2000:])
    if ranks == 2:
        assert "mpirun" in names, names
        assert seen, "mpirun always listens (PMIx, out of band): the probe saw none, so it cannot see"
    assert beyond_loopback(seen) == [], (cmd, seen)


def test_the_listener_probe_sees_this_process_listen_and_judges_addresses():
    import socket

    s = socket.socket()
    try:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        found = [f for f in listeners(os.getpid()) if f[1] == port]
        assert [f[0] for f in found] == ["127.0.0.1"] and beyond_loopback(found) == []
    finally:
        s.close()
    assert beyond_loopback([("0.0.0.0", 1, ("eth0", "lo"))]) == [("0.0.0.0", 1, ("eth0", "lo"))]
    assert beyond_loopback([("::", 1, ("eth0", "lo")), ("10.0.0.2", 2, ("eth0", "lo"))]) != []
    assert beyond_loopback([("0.0.0.0", 1, ("lo",)), ("::", 2, ("lo",)), ("::1", 3, ("eth0", "lo")),
                            ("127.0.0.5", 4, ("eth0", "lo"))]) == []
