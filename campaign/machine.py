"""How LIGGGHTS is started on this machine: the binary, MPI, measured throughput.

A machine profile is separate from what runs (the decks) and where (the
executors).  Override with environment variables:

    CAMPAIGN_LIGGGHTS   the LIGGGHTS binary (default: liggghts)
    CAMPAIGN_MPIRUN     the MPI launcher (default: mpirun)

A run on this machine (``loopback``, the default) cannot be reached from the network.  Without care every
LIGGGHTS, even a single rank, listens on all interfaces (Open MPI's TCP transport, ports 1024-...), and so do
the ``orted`` of a single rank and ``mpirun``, whose out-of-band listener binds every interface whatever
``oob_tcp_if_include`` says.  So a local run

- starts in a network namespace of its own that holds only the loopback interface (``unshare --net``; as a
  user who is not root, inside a user namespace too), when this machine allows it (probed once); and
- is given ``LOOPBACK_MPI``: shared memory and self between ranks, no daemon for a single rank, the
  loopback interface for whatever still uses TCP.  Where no namespace can be made, this keeps a single rank
  from listening at all, and ``Machine.exposed`` says that an MPI launcher still would.

A batch job (``campaign exec-run``) leaves MPI to the cluster's own settings.  An ``OMPI_MCA_*`` variable the
user set wins over ours.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import SetupError

# What a run costs (read/cost.py): a bed runs SETTLE_STEPS_FACTOR x its pour's minimum settling steps, an impact
# IMPACT_STOP_FRACTION of its step cap (it stops at rest); each costs steps x grains / THROUGHPUT_<kind> + steps x
# <kind>_STEP_S (the impactor's mesh, the walls: work that does not grow with the bed) + <kind>_STARTUP_S
# core-seconds.  Fitted by `bench/throughput.py --fit --hold-out demo` on the 11 runs of Fig. 2's campaign at draft
# (beds of 19-59k grains, impacts 0.5-5 m/s, -j 2 on this 2-core machine) and scored on the demo's runs, held out:
# every bed and impact of both within +-30 % of its estimate (0.79-1.15; bench/results/throughput.md).  The tiny
# level's runs (~1,000 grains, for tests) cost less than it says (0.2-0.7x): not what it is fitted for.
SETTLE_STEPS_FACTOR = 2.19
THROUGHPUT_BED = 2.25e6
BED_STEP_S = 0.0
BED_STARTUP_S = 0.0
THROUGHPUT_IMPACT = 2.15e6
IMPACT_STOP_FRACTION = 0.329
IMPACT_STEP_S = 2.52e-3
IMPACT_STARTUP_S = 0.0

# A settling bed leaves a checkpoint this often (minutes of its expected pace; bed.checkpoint.0 / .1 in turn): a run
# stopped by a killed runner, a session's end or a batch job's time limit goes on from it and loses less than this.
CHECKPOINT_MINUTES = 10.0

# Open MPI 4.1 / PMIx on one host: ranks talk through shared memory (vader) and themselves; the run-time's
# out-of-band channel and PMIx's listener only on the loopback interface, IPv4 only.
LOOPBACK_MPI = {
    "OMPI_MCA_btl": "self,vader",
    "OMPI_MCA_btl_tcp_if_include": "lo",
    "OMPI_MCA_oob_tcp_if_include": "lo",
    "OMPI_MCA_oob_tcp_disable_ipv6_family": "1",
    "OMPI_MCA_ess_singleton_isolated": "1",  # a single rank starts no orted (LIGGGHTS never spawns)
    "PMIX_MCA_ptl_tcp_if_include": "lo",
    "PMIX_MCA_ptl_tcp_disable_ipv6_family": "1",
}
_LO_UP = 'ip link set lo up && exec "$@"'


def _minutes(text: str) -> float:
    """$CAMPAIGN_CHECKPOINT_MINUTES: a number of minutes, 0 or more (0: no checkpoints); else a SetupError naming it."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value >= 0 or value == float("inf"):
        raise SetupError(f"$CAMPAIGN_CHECKPOINT_MINUTES={text!r}: minutes between a settling bed's checkpoints, "
                         "a number 0 or more (0: none)")
    return value


@functools.lru_cache(maxsize=None)
def netns_prefix() -> tuple[str, ...] | None:
    """The argv prefix that runs a command in a new network namespace with only the loopback interface up, or
    None where this machine allows none (no unshare or ip, or namespaces refused).  Probed once a process."""
    unshare, ip = shutil.which("unshare"), shutil.which("ip")
    sh = shutil.which("sh")
    if not (unshare and ip and sh):
        return None
    ns = ["--net"] if os.geteuid() == 0 else ["--user", "--map-root-user", "--net"]
    prefix = (unshare, *ns, "--", sh, "-c", _LO_UP.replace("ip ", f"{ip} ", 1), "sh")
    try:
        probe = subprocess.run([*prefix, sh, "-c", "cat /proc/net/dev"], capture_output=True, text=True,
                               timeout=20, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError):
        return None
    ifaces = {line.split(":")[0].strip() for line in probe.stdout.splitlines()[2:] if ":" in line}
    return prefix if probe.returncode == 0 and ifaces == {"lo"} else None


@dataclass(frozen=True)
class Machine:
    liggghts: str = "liggghts"
    mpirun: str = "mpirun"
    mpi_args: tuple[str, ...] = ()
    line_buffer: bool = True  # stdbuf -oL: keeps ERROR text that MPI_Abort would lose on a pipe
    settle_steps_factor: float = SETTLE_STEPS_FACTOR  # of a bed's minimum settling steps it runs
    throughput_bed: float = THROUGHPUT_BED
    bed_step_s: float = BED_STEP_S
    bed_startup_s: float = BED_STARTUP_S
    impact_stop_fraction: float = IMPACT_STOP_FRACTION  # of an impact's step cap it runs before it is at rest
    throughput_impact: float = THROUGHPUT_IMPACT
    impact_step_s: float = IMPACT_STEP_S
    impact_startup_s: float = IMPACT_STARTUP_S
    loopback: bool = True  # a run of this machine: MPI on shared memory and loopback only (LOOPBACK_MPI)
    checkpoint_minutes: float = CHECKPOINT_MINUTES  # a settling bed leaves a checkpoint this often (0: never)

    def env(self) -> dict[str, str]:
        """What a run's environment adds: the loopback MPI settings the user's environment does not set."""
        if not self.loopback:
            return {}
        return {k: v for k, v in LOOPBACK_MPI.items() if k not in os.environ}

    def isolated(self) -> bool:
        """Do this machine's local runs start in a loopback-only network namespace?"""
        return self.loopback and netns_prefix() is not None

    def exposed(self, ranks: int) -> bool:
        """Would a run of ``ranks`` ranks listen beyond loopback (an MPI launcher with no namespace to run in)?"""
        return self.loopback and ranks > 1 and not self.isolated()

    def core_seconds(self, kind: str, steps: float, grains: int) -> float:
        """The expected core-seconds of a bed or an impact of ``grains`` that runs ``steps`` steps."""
        if kind == "bed":
            return steps * (grains / self.throughput_bed + self.bed_step_s) + self.bed_startup_s
        return steps * (grains / self.throughput_impact + self.impact_step_s) + self.impact_startup_s

    def cost_note(self) -> str:
        """The cost model in words (``campaign plan``, bench/results/throughput.md)."""
        return (f"a bed {self.settle_steps_factor:.3g} x its minimum settling steps at {self.throughput_bed:.3g} "
                f"particle-steps per core-second + {1e3 * self.bed_step_s:.3g} ms a step + {self.bed_startup_s:.3g} s; "
                f"an impact {self.impact_stop_fraction:.3g} of its step cap at {self.throughput_impact:.3g} + "
                f"{1e3 * self.impact_step_s:.3g} ms a step + {self.impact_startup_s:.3g} s")

    @classmethod
    def from_env(cls) -> "Machine":
        m = cls()
        if os.environ.get("CAMPAIGN_LIGGGHTS"):
            m = replace(m, liggghts=os.environ["CAMPAIGN_LIGGGHTS"])
        if os.environ.get("CAMPAIGN_MPIRUN"):
            m = replace(m, mpirun=os.environ["CAMPAIGN_MPIRUN"])
        if os.environ.get("CAMPAIGN_CHECKPOINT_MINUTES"):
            m = replace(m, checkpoint_minutes=_minutes(os.environ["CAMPAIGN_CHECKPOINT_MINUTES"]))
        return m

    def binary(self) -> str:
        path = shutil.which(self.liggghts)
        if not path:
            raise SetupError(f"LIGGGHTS binary {self.liggghts!r} not found on PATH "
                             "(install it with: apt-get install liggghts openmpi-bin, or run ./setup.sh)")
        return path

    def version(self) -> str:
        """The banner of the binary, e.g. 'LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32'.

        Asking the binary takes ~0.5 s, so the answer is kept in the user's cache
        ($XDG_CACHE_HOME/impact-campaign), keyed by the binary's path, size and modification time."""
        exe = self.binary()
        cache = _version_cache(exe)
        if cache is not None and cache.is_file():
            text = cache.read_text().strip()
            if text:
                return text
        version = self._ask_version(exe)
        if cache is not None:
            try:
                cache.parent.mkdir(parents=True, exist_ok=True)
                tmp = cache.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(version + "\n")
                os.replace(tmp, cache)
            except OSError:
                pass  # a read-only home: ask the binary again next time
        return version

    def _ask_version(self, exe: str) -> str:
        try:
            # "-log none": LIGGGHTS would otherwise leave a log.liggghts in the current folder
            out = subprocess.run([exe, "-log", "none", "-h"], capture_output=True, text=True, timeout=60,
                                 stdin=subprocess.DEVNULL).stdout
        except (OSError, subprocess.SubprocessError) as exc:
            raise SetupError(f"cannot run {exe} -h: {exc}") from None
        for line in out.splitlines():
            if line.startswith("LIGGGHTS") and "Version" in line:
                inner = line.split("(", 1)[-1].rstrip(")")
                return inner.replace("Version ", "").split(" by ")[0].strip()
        raise SetupError(f"{exe} -h printed no LIGGGHTS version banner")

    def command(self, deck: str, ranks: int = 1, variables: dict[str, str] | None = None) -> list[str]:
        """The argv that runs ``deck`` in the current folder with ``ranks`` MPI ranks, setting the deck's ``index``
        ``variables`` (LIGGGHTS' ``-var name value``)."""
        exe = self.binary()
        core = [exe, "-in", deck, "-log", "log.liggghts"]
        for name, value in (variables or {}).items():
            core += ["-var", name, str(value)]
        if ranks > 1:
            mpi = shutil.which(self.mpirun)
            if not mpi:
                raise SetupError(f"MPI launcher {self.mpirun!r} not found (apt-get install openmpi-bin)")
            extra = list(self.mpi_args)
            if os.geteuid() == 0 or self.isolated():  # a user namespace maps the user to root
                extra.append("--allow-run-as-root")
            if ranks > (os.cpu_count() or 1):
                extra.append("--oversubscribe")
            core = [mpi, "-np", str(ranks), *extra, *core]
        if self.line_buffer and shutil.which("stdbuf"):
            core = ["stdbuf", "-oL", "-eL", *core]
        if self.isolated():
            core = [*netns_prefix(), *core]
        return core


def _version_cache(exe: str) -> Path | None:
    """The cache file of a binary's version banner, or None if the binary cannot be stat'ed."""
    try:
        real = os.path.realpath(exe)
        st = os.stat(real)
    except OSError:
        return None
    key = hashlib.sha256(f"{real}\0{st.st_size}\0{st.st_mtime_ns}".encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "impact-campaign" / f"liggghts-version-{key}"
