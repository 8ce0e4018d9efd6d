"""What a plan costs before it runs: core-seconds, grains, disk, and the budget a run may not pass unasked.

Pure but for reading which runs are done (status.json): ``plan_cost`` prices every run of a plan,
``check_budget`` refuses a campaign whose runs still to do pass ``[run] max_core_hours`` or
``max_disk_gb`` unless the user said yes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import CampaignError
from ..machine import Machine
from ..rundir.identity import Namer
from ..rundir.state import State
from ..rundir.store import effective_state

# Disk a run leaves, measured on a tiny campaign (968 grains; `campaign run` of campaigns/tiny.toml at 2 m/s with
# [output] snapshot_interval = 0.005): the bed's folder 458 kB (bed.restart 337 kB, 348 B a grain; bed.dump and
# logs the rest), an impact's 178 kB without snapshots (logs, history), a snapshot 122 kB (126 B a grain, binary
# VTP).  Rounded up, so that an estimate is not under what lands.
BED_BYTES_PER_GRAIN = 500.0
BED_BYTES_FIXED = 100e3
IMPACT_BYTES_FIXED = 250e3
SNAPSHOT_BYTES_PER_GRAIN = 130.0


def expected_steps(p, machine) -> float:
    """The steps a bed or an impact is expected to run: a bed its pour's minimum steps x the machine's settling factor
    (then settled; a bed poured with a lower friction settles again once the material's is restored), or, given a
    settling floor, at least the step past which the floor acts (a bed is given a floor because its grains are not
    expected to come below the threshold); an impact the machine's stop fraction of its step cap (it stops once at
    rest)."""
    if p.kind == "bed":
        settle = max(p.min_settle_steps * machine.settle_steps_factor, p.floor_after_steps if p.settle_floor > 0 else 0)
        return float(settle + p.resettle_steps)
    return float(p.max_steps * machine.impact_stop_fraction)


def bed_particle_steps(p, machine=None) -> float:
    """The estimated particle-steps of a bed deck (``expected_steps`` x its grains)."""
    return expected_steps(p, machine or Machine()) * p.n_grains_estimate


def core_seconds(p, grains: int, machine) -> float:
    """The cost model: a bed's or an impact's expected core-seconds (``Machine.core_seconds``)."""
    return machine.core_seconds(p.kind, expected_steps(p, machine), grains)


def bed_disk_bytes(p) -> float:
    return BED_BYTES_FIXED + BED_BYTES_PER_GRAIN * p.n_grains_estimate


def impact_snapshots(p) -> int:
    """Snapshots an impact writes at most (every ``dump_every`` steps up to its cap, and the first)."""
    return p.max_steps // p.dump_every + 1 if p.dump_every else 0


def impact_disk_bytes(p, n_grains: int) -> float:
    return IMPACT_BYTES_FIXED + impact_snapshots(p) * SNAPSHOT_BYTES_PER_GRAIN * n_grains


@dataclass(frozen=True)
class Cost:
    """A plan's price: every figure over all its runs, and over the ones not done yet (``*_todo``)."""

    cases: int
    runs: int
    runs_todo: int
    grains_max: int  # the largest run's grains
    core_seconds: float
    core_seconds_todo: float
    disk_bytes: float
    disk_bytes_todo: float

    @property
    def core_hours_todo(self) -> float:
        return self.core_seconds_todo / 3600.0

    def to_dict(self) -> dict:
        return {**self.__dict__, "core_hours_todo": self.core_hours_todo}


def run_costs(plan, machine) -> list[tuple[object, float, float, int]]:
    """(params, core-seconds, disk bytes, grains) of every run of ``plan``, beds first."""
    out = [(b.params, core_seconds(b.params, b.params.n_grains_estimate, machine), bed_disk_bytes(b.params),
            b.params.n_grains_estimate) for b in plan.beds]
    out += [(i.params, core_seconds(i.params, i.scene.n_grains, machine),
             impact_disk_bytes(i.params, i.scene.n_grains), i.scene.n_grains) for i in plan.impacts]
    return out


def core_seconds_left(estimate: float, expected: float, progress: dict | None, ranks: int) -> float:
    """A run's core-seconds still to go: its estimate until it has stepped; then the steps it is expected to run
    (at least a tenth more than it has, as it still runs) at its own measured pace."""
    step, elapsed = (progress or {}).get("step"), (progress or {}).get("elapsed_s")
    if not step or not elapsed:
        return max(0.0, estimate - (elapsed or 0.0) * ranks)
    pace = elapsed * ranks / step  # core-seconds a step, start-up included
    return max(expected - step, 0.1 * step) * pace


def eta_seconds(left: dict[str, float], needs: dict[str, str | None], ranks: dict[str, int], cores: int) -> float:
    """The wall time until every run of ``left`` ({run: core-seconds to go}) is done on ``cores``: the longer of
    the work spread over the cores and the longest chain (a bed, then its longest impact), each run on its
    ranks (a run not started: one rank)."""
    if not left:
        return 0.0
    def wall(name):
        return left[name] / max(1, ranks.get(name, 1))
    chain = max(wall(n) + (wall(needs[n]) if needs.get(n) in left else 0.0) for n in left)
    return max(chain, sum(left.values()) / max(1, cores))



def plan_cost(plan, machine, cdir: Path | None, version: str) -> Cost:
    """The price of ``plan``; a run done in ``cdir`` costs nothing more (``cdir`` None: nothing is done)."""
    name_of = Namer(version)
    costs = run_costs(plan, machine)
    done = [cdir is not None and effective_state(Path(cdir) / name_of(p)) == State.DONE for p, *_ in costs]
    return Cost(cases=len(plan.impacts), runs=len(costs), runs_todo=done.count(False),
                grains_max=max((g for *_, g in costs), default=0),
                core_seconds=sum(c for _, c, _, _ in costs),
                core_seconds_todo=sum(c for (_, c, _, _), d in zip(costs, done) if not d),
                disk_bytes=sum(b for _, _, b, _ in costs),
                disk_bytes_todo=sum(b for (_, _, b, _), d in zip(costs, done) if not d))


class BudgetError(CampaignError):
    """A campaign would cost more than its budget; nothing was started."""

    exit_code = 4


def check_budget(spec, cost: Cost, yes: bool = False) -> None:
    """Refuse (BudgetError) runs still to do that pass ``[run] max_core_hours`` or ``max_disk_gb``, unless ``yes``."""
    if yes:
        return
    over = []
    if cost.core_hours_todo > spec.run.max_core_hours:
        over.append(f"~{cost.core_hours_todo:,.1f} core-hours (largest run {cost.grains_max:,} grains) against "
                    f"[run] max_core_hours = {spec.run.max_core_hours:g}")
    if cost.disk_bytes_todo / 1e9 > spec.run.max_disk_gb:
        over.append(f"~{cost.disk_bytes_todo / 1e9:,.1f} GB of disk against [run] max_disk_gb = "
                    f"{spec.run.max_disk_gb:g}")
    if over:
        raise BudgetError(f"campaign {spec.name}: its {cost.runs_todo} run(s) to do would take " + " and ".join(over)
                          + "; nothing was started (raise the budget in the spec, or run with --yes)")
