"""The bed: grains poured into the scene's cylinder and settled, the restart every impact on it starts from.

Its reduction measures the settled bed (free surface, solid fraction, bulk density: ``bed.json``) and
writes the ``surface.in`` the impact decks include.

A bed that settles for long leaves a checkpoint every ``Machine.checkpoint_minutes`` (``bed.checkpoint.0`` and ``.1``
in turn; writing one leaves the settling step for step as it was), and an attempt after one that was stopped
(a killed runner, a requeued batch job, a not-settled bed given more time) goes on from the last of them its screen
says LIGGGHTS finished writing, at the timestep still in force (``resume``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..model.contacts import Contacts
from ..outputs.bed import measure_bed
from ..rundir.identity import IDENTITY_DEFAULT, params_dict
from ..rundir.integrity import SCREEN, sha256_of
from ..rundir.store import atomic_write, write_json
from .base import RunKind
from .deck import context, fmt_num, render_template
from .ranks import decomposition


@dataclass(frozen=True)
class BedZone:
    """One zone of a refined bed as it is poured: its grains into its cup of the insertion column."""

    grain_bins: tuple[tuple[float, float], ...]  # (diameter, number fraction)
    radius: float  # of its cup (the insertion column's for the outermost)
    z_lo: float  # its cup's bottom in the insertion column (the column's bottom for the outermost)
    z_bottom: float  # the same bottom in the settled bed (what the segregation check compares with)
    mass: float  # kg of grains poured into the zone
    insert_seed: int
    distribution_seed: int
    n_grains_estimate: int
    # settled when the zone's mean kinetic energy a grain is below this (J): the bed's rule in the zone's own mean
    # grain (settle_ke m g d of its d), not the finest zone's; its grains told from the next zone's by their mass,
    # below mass_max (kg; 0: the outermost zone, no bound)
    settle_ke: float
    mass_max: float


@dataclass(frozen=True)
class BedParams:
    material: str
    container: str
    fidelity: str
    seed: int
    seeds: tuple[int, ...]  # primes > 10000 for LIGGGHTS' random streams
    grain_bins: tuple[tuple[float, float], ...]  # (diameter, number fraction)
    grain_density: float
    bed_radius: float
    bed_depth: float  # target depth of the settled bed
    wall_is_real: bool
    box: tuple[float, float, float, float, float, float]
    insert_radius: float
    insert_zlo: float
    insert_zhi: float
    mass_in_region: float
    timestep: float
    dt_warn: float  # LIGGGHTS warns above this fraction of the Rayleigh or Hertz time
    skin: float
    g: float
    contacts: Contacts
    settle_ke: float  # J per grain: settled below this mean kinetic energy (a refined bed: each zone's own, BedZone)
    check_every: int  # steps between settle checks
    min_settle_steps: int
    max_settle_steps: int
    n_grains_estimate: int
    pour_friction: float | None = None  # grain-grain friction while pouring, then the material's (None: the
    # material's own preparation: its pour_friction if it has one, as a calibrated material does)
    resettle_steps: int = 0  # steps to settle again once the friction is restored
    # the sector of the scene (degrees: 360, 180 or 90), its planes x = 0 / y = 0 frictionless walls of type 4
    sector: float = field(default=360.0, metadata={IDENTITY_DEFAULT: 360.0})
    # a refined bed's zones, finest first (empty: a homogeneous bed of grain_bins, poured at once)
    zones: tuple[BedZone, ...] = field(default=(), metadata={IDENTITY_DEFAULT: ()})
    # past this step a bed still settling is settled once below settle_floor x its threshold (each zone its own;
    # 0: never): the floor of a rolling model whose grains at rest never come below the threshold (Fidelity)
    settle_floor: float = field(default=0.0, metadata={IDENTITY_DEFAULT: 0.0})
    floor_after_steps: int = field(default=0, metadata={IDENTITY_DEFAULT: 0})
    # a refined bed's zones settle as the places they fill in the settled bed (1), or as their grains, told by mass
    # wherever they lie (0; Fidelity.settle_in_place)
    settle_in_place: int = field(default=0, metadata={IDENTITY_DEFAULT: 0})

    kind = "bed"
    templates = ("bed.in.j2",)  # entry templates of its decks (identity hashes their closure)

    def to_dict(self) -> dict:
        return params_dict(self)


def render_bed(params) -> dict[str, str]:
    """The bed deck of a BedParams: {'in.bed': text}."""
    return {"in.bed": render_template("bed.in.j2", {"p": context(params)})}


def all_bins(params) -> tuple[tuple[float, float], ...]:
    """Every grain size of a bed: its zones' (a refined bed) or its own bins."""
    return tuple(b for z in params.zones for b in z.grain_bins) if params.zones else params.grain_bins


def measure(run_dir: Path, params) -> dict:
    """The settled bed of a bed run measured on its dump (``outputs.bed.measure_bed``; reads only)."""
    zones = [(z.radius, z.z_bottom, max(d for d, _ in z.grain_bins)) for z in params.zones]
    return measure_bed(Path(run_dir) / "bed.dump", params.bed_radius, max(d for d, _ in all_bins(params)),
                       params.grain_density, sector=params.sector, zones=zones)


SETTLED_RE = re.compile(r"^CAMPAIGN settled step (\d+)", re.MULTILINE)
AT_FLOOR_RE = re.compile(r"^CAMPAIGN settled at the floor step (\d+)", re.MULTILINE)


def how_settled(run_dir: Path) -> dict:
    """The step a bed settled at, and whether by its threshold or at its rolling model's floor (its screen)."""
    try:
        text = (Path(run_dir) / SCREEN).read_text(errors="replace")
    except FileNotFoundError:
        return {}
    settled = SETTLED_RE.search(text)
    return {"settled_step": int(settled.group(1)), "settled_at_floor": bool(AT_FLOOR_RE.search(text))} if settled else {}


def reduce_bed(run_dir: Path, params) -> dict:
    run_dir = Path(run_dir)
    m = {**measure(run_dir, params), **how_settled(run_dir)}
    write_json(run_dir / "bed.json", m)
    atomic_write(run_dir / "surface.in", f"variable z_surface equal {m['z_surface']:.9g}\n")
    return {"bed": m}


def bed_label(p) -> str:
    return f"bed s{p.seed} ({p.n_grains_estimate:,} grains)"


def bed_deck_variables(p: BedParams, ranks: int) -> dict[str, str]:
    """The deck's box and grid on ``ranks`` ranks (``ranks.decomposition``: padded where that evens the grains)."""
    return decomposition(p, ranks).deck_variables()


CHECKPOINTS = ("bed.checkpoint.0", "bed.checkpoint.1", "bed.checkpoint.0.sha256", "bed.checkpoint.1.sha256")
# printed by the deck once write_restart has returned: the file is whole
CHECKPOINT_RE = re.compile(r"^CAMPAIGN checkpoint step (\d+) timestep (\S+) file bed\.checkpoint\.([01])[ \t]*$",
                           re.MULTILINE)


def last_checkpoint(run_dir: Path, params: BedParams) -> dict | None:
    """The checkpoint a new attempt of a bed goes on from: the last one the screen of the attempt before says
    LIGGGHTS finished writing, if it was written at the timestep now in force (a halved step starts afresh) and its
    file is the one the deck took the digest of; else None (an older line's file may be the one a killed write was
    overwriting; a restart file cut short can make LIGGGHTS write without end)."""
    try:
        text = (Path(run_dir) / SCREEN).read_text(errors="replace")
    except FileNotFoundError:
        return None
    found = list(CHECKPOINT_RE.finditer(text))
    if not found:
        return None
    step, timestep, slot = found[-1].groups()
    path = Path(run_dir) / CHECKPOINTS[int(slot)]
    if timestep != fmt_num(params.timestep) or not path.is_file():
        return None
    try:
        recorded = (path.parent / f"{path.name}.sha256").read_text().split()
    except (FileNotFoundError, UnicodeDecodeError):
        return None
    if not recorded or recorded[0] != sha256_of(path):
        return None
    return {"step": int(step), "slot": int(slot), "file": path.name, "sha256": recorded[0]}


def checkpoint_every(params: BedParams, ranks: int, machine) -> int:
    """Steps between a settling bed's checkpoints: ``machine.checkpoint_minutes`` at its expected pace, whole checks
    (0: none, when the bed would settle sooner at most or the machine asks for none)."""
    if machine.checkpoint_minutes <= 0:
        return 0
    steps = machine.checkpoint_minutes * 60.0 * machine.throughput_bed * ranks / max(1, params.n_grains_estimate)
    every = math.ceil(steps / params.check_every) * params.check_every
    return every if every < params.max_settle_steps - params.min_settle_steps else 0


def checkpoint_variables(params: BedParams, ranks: int, machine, checkpoint: dict | None) -> dict[str, str]:
    """The deck's -var values: how often it leaves a checkpoint, and the one it goes on from (-1: none)."""
    return {"checkpoint_every": str(checkpoint_every(params, ranks, machine)),
            "resume_slot": str(checkpoint["slot"] if checkpoint else -1)}


KIND = RunKind("bed", BedParams, "in.bed", ("bed.restart", "bed.dump"), ("bed.json", "surface.in"), render_bed,
               reduce_bed, label=bed_label, deck_variables=bed_deck_variables, resume=last_checkpoint,
               checkpoint_variables=checkpoint_variables, checkpoints=CHECKPOINTS)
