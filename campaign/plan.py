"""From a spec to runs: expand the sweep, size each scene, group impacts onto shared beds.

A run's parameters are a frozen dataclass holding every number its deck needs
(nothing is looked up while rendering).  Beds are runs too: impacts that share a
material, container, fidelity, seed and grain sizes share one bed, sized for the
most demanding of them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

from .errors import SpecError
from .kinds.bed import BedParams, BedZone
from .kinds.impact import ImpactParams
from .model.contacts import contacts_for, for_sector, simulated_material
from .model.paper import G_EARTH
from .model.scene import (FIDELITY, Case, Fidelity, Scene, bed_zones, round_step, sector_fraction, settle_estimate,
                          size_scene)
from .model.seeds import primes_for
from .model.spec import Spec
from .rundir.identity import Namer, number_label

BED_INSERT_FRACTION = 0.30  # solid fraction of the random insertion before settling
DT_WARN_FACTOR = 1.25  # LIGGGHTS' own check warns when dt exceeds 1.25x the level's fraction
GHOST_DIAMETER_FACTOR = 0.5  # ghost atom carrying the impactor's mass: this * smallest grain


@dataclass(frozen=True)
class PlannedImpact:
    case: Case
    scene: Scene
    params: ImpactParams


@dataclass(frozen=True)
class PlannedBed:
    params: BedParams
    impacts: tuple[int, ...]  # indices into Plan.impacts


@dataclass(frozen=True)
class Plan:
    spec: Spec
    beds: tuple[PlannedBed, ...]
    impacts: tuple[PlannedImpact, ...]


def bed_params(spec: Spec, scene: Scene, radius: float, depth: float, wall_is_real: bool, top_clearance: float,
               fid: Fidelity, seed: int, impactor_radius: float = 0.0, crater_depth: float = 0.0) -> BedParams:
    """The bed of a group of cases; a refined level's zones are sized for the largest ``impactor_radius`` and
    the deepest predicted ``crater_depth`` of the group."""
    mat = simulated_material(spec.material, fid, None, spec.modulus)
    pour = spec.pour_friction if spec.pour_friction is not None else mat.pour_friction
    frac = sector_fraction(fid.sector)
    zones = bed_zones(mat, scene.coarse_graining, fid, impactor_radius, crater_depth, radius, depth)
    d_max = max(d for z in zones for d, _ in z.grain_bins)
    insert_radius = radius - 0.5 * d_max
    mass = mat.bulk_density * math.pi * radius**2 * depth * frac
    column = mass / (scene.grain_density * BED_INSERT_FRACTION * math.pi * insert_radius**2 * frac)
    insert_zlo = 0.5 * d_max
    insert_zhi = insert_zlo + column
    ztop = max(insert_zhi, depth * 1.15 + top_clearance) + 2 * d_max
    half = radius + d_max
    # a sector's box ends a largest grain behind its planes (a tight box splits evenly over the ranks)
    xlo = -d_max if fid.sector <= 90.0 else -half
    ylo = -d_max if fid.sector < 360.0 else -half
    m_grain = scene.grain_density * math.pi / 6 * scene.d_mean**3
    # the bed needs only the Rayleigh bound (no impact yet)
    dt = round_step(fid.dt_fraction * scene.rayleigh_time_bed)
    t_settle = settle_estimate(depth, G_EARTH, BED_INSERT_FRACTION, mat.packing_fraction)
    check_every = max(1, int(round(0.01 / dt)))
    min_steps = int(math.ceil(math.sqrt(2 * column / G_EARTH) / dt / check_every)) * check_every
    max_steps = int(math.ceil(3 * t_settle / dt / check_every)) * check_every
    seeds = primes_for(seed)
    return BedParams(
        material=mat.id, container=spec.container.id, fidelity=fid.name, seed=seed,
        seeds=seeds, grain_bins=scene.grain_bins, grain_density=scene.grain_density,
        bed_radius=radius, bed_depth=depth, wall_is_real=wall_is_real,
        box=(xlo, half, ylo, half, 0.0, ztop),
        insert_radius=insert_radius, insert_zlo=insert_zlo, insert_zhi=insert_zhi, mass_in_region=mass,
        timestep=dt, dt_warn=DT_WARN_FACTOR * fid.dt_fraction, skin=scene.skin, g=G_EARTH,
        contacts=for_sector(contacts_for(mat, None, spec.container, wall_is_real), fid.sector),
        settle_ke=fid.settle_ke * m_grain * G_EARTH * scene.d_mean, check_every=check_every,
        min_settle_steps=min_steps, max_settle_steps=max_steps,
        n_grains_estimate=sum(z.n_grains for z in zones),
        pour_friction=pour,
        resettle_steps=(10 * check_every if pour is not None else 0),
        sector=fid.sector,
        zones=(pour_zones(zones, seeds, mat.bulk_density, depth, insert_zlo, column, scene.grain_density,
                          fid.settle_ke, fid.refine_ratio) if len(zones) > 1 else ()),
        settle_floor=fid.settle_floor,
        floor_after_steps=(int(math.ceil(fid.settle_floor_after * min_steps / check_every)) * check_every
                           if fid.settle_floor > 0 else 0),
        settle_in_place=fid.settle_in_place if len(zones) > 1 else 0,
    )


# LIGGGHTS seeds of a refined bed's zones past the first (which pours with the bed's own insertion and distribution
# seeds, seeds[0] and seeds[1]): (insertion, distribution) indices into primes_for's, taken from its end; the
# particle templates of every zone share the bed's (a template of constant radius draws nothing).
ZONE_SEEDS = ((11, 10), (9, 8), (7, 6))


def pour_zones(zones, seeds, bulk_density: float, depth: float, insert_zlo: float, column: float,
               grain_density: float, settle_fraction: float, refine_ratio: float) -> tuple:
    """A refined bed's zones as poured: each cup's bottom mapped from the settled bed onto the insertion column
    (which settles uniformly by depth / column) and the zone's mass at the bed's bulk density; each zone settled in
    its own mean grain's units (``zone_settle_ke``) and its grains told apart by mass (``zone_mass_bounds``)."""
    if len(zones) - 1 > len(ZONE_SEEDS):
        raise ValueError(f"{len(zones)} zones: a bed holds at most {len(ZONE_SEEDS) + 1}")
    bounds = zone_mass_bounds([z.grain_bins for z in zones], grain_density, refine_ratio)
    out = []
    for k, z in enumerate(zones):
        i, j = (0, 1) if k == 0 else ZONE_SEEDS[k - 1]
        out.append(BedZone(grain_bins=z.grain_bins, radius=z.radius,
                           z_lo=insert_zlo + z.z_bottom / depth * column, z_bottom=z.z_bottom,
                           mass=bulk_density * z.volume, insert_seed=seeds[i], distribution_seed=seeds[j],
                           n_grains_estimate=z.n_grains,
                           settle_ke=zone_settle_ke(z.grain_bins, grain_density, settle_fraction),
                           mass_max=bounds[k]))
    return tuple(out)


def zone_settle_ke(bins, grain_density: float, settle_fraction: float) -> float:
    """A zone settles below ``settle_fraction`` m g d a grain of its own mean grain (d its bins' number mean, m the
    mass of that d): the homogeneous bed's rule, so the finest zone settles as a homogeneous bed of its grains does
    and a zone of grains r times coarser below r^4 times that (its grains r^3 heavier, r taller)."""
    d = sum(f * di for di, f in bins)
    return settle_fraction * grain_density * math.pi / 6 * d**3 * G_EARTH * d


def zone_mass_bounds(zone_bins, grain_density: float, refine_ratio: float) -> tuple[float, ...]:
    """Each zone's upper bound on its grains' mass (kg; 0.0 for the outermost: none), the geometric mean of its
    heaviest grain's and the next zone's lightest: the deck groups a zone's grains by it to check their settling.
    Grains of two zones that overlap in size cannot be told apart: a SpecError on the ratio that makes them."""
    mass = [[grain_density * math.pi / 6 * d**3 for d, _ in bins] for bins in zone_bins]
    out = []
    for k in range(len(mass) - 1):
        heaviest, lightest = max(mass[k]), min(mass[k + 1])
        if heaviest >= lightest:
            d_hi, d_lo = max(d for d, _ in zone_bins[k]), min(d for d, _ in zone_bins[k + 1])
            raise SpecError("scene.refine_ratio", refine_ratio,
                            f"a refined bed tells its zones' grains apart by size, but zone {k + 1}'s reach "
                            f"{d_hi * 1e3:.4g} mm and zone {k + 2}'s start at {d_lo * 1e3:.4g} mm: a ratio above "
                            f"{refine_ratio * d_hi / d_lo:.4g} (at most 2), or the material's narrower size range")
        out.append(math.sqrt(heaviest * lightest))
    return tuple(out) + (0.0,)


def impact_params(spec: Spec, case: Case, scene: Scene, bed: BedParams, bed_dir: str, fid: Fidelity) -> ImpactParams:
    imp = case.impactor
    dt = scene.timestep
    chunk = max(1, int(round(0.001 / dt)))  # rest checks every ~1 ms
    max_steps = int(math.ceil(scene.duration_cap / dt / chunk)) * chunk
    ghost_d = GHOST_DIAMETER_FACTOR * scene.d_min
    relax = 0 if abs(case.g_eff - bed.g) < 1e-9 else int(math.ceil(0.02 / dt))
    return ImpactParams(
        bed_dir=bed_dir, bed_radius=bed.bed_radius, wall_is_real=bed.wall_is_real, box=bed.box,
        grain_density=scene.grain_density,
        impactor=imp.id, shape=imp.shape, radius=imp.radius, mass=imp.mass, height=imp.height,
        v_c=case.v_c, g_eff=case.g_eff, g_bed=bed.g, relax_steps=relax,
        contacts=for_sector(contacts_for(simulated_material(case.material, fid, case.v_c, case.modulus), imp,
                                         case.container, bed.wall_is_real), fid.sector),
        timestep=dt, dt_warn=DT_WARN_FACTOR * fid.dt_fraction, skin=scene.skin, gap=scene.gap, v_start=scene.v_start, mesh_level=fid.mesh_level,
        ghost_diameter=ghost_d, ghost_density=imp.mass / (math.pi / 6 * ghost_d**3),
        output_every=scene.output_every, max_steps=max_steps, chunk_steps=chunk,
        rest_speed=max(0.01, fid.rest_speed_fraction * case.v_c),
        rest_chunks=max(1, int(round(fid.rest_time / (chunk * dt)))),
        frozen_beyond=(fid.active_radius_factor * imp.radius if fid.active_radius_factor else 0.0),
        frozen_below=(max(0.0, bed.bed_depth - scene.predicted_depth - fid.active_depth_factor * imp.radius)
                      if fid.active_depth_factor else 0.0),
        dump_every=(max(1, int(round(spec.snapshot_interval / dt))) if spec.snapshot_interval else 0),
        sector=fid.sector,
    )


def cases(spec: Spec) -> list[Case]:
    return [Case(impactor=i, material=spec.material, container=spec.container, v_c=v, g_eff=g, seed=s,
                 modulus=spec.modulus)
            for s, i, g, v in itertools.product(spec.seeds, spec.impactors, spec.g_eff, spec.v_c)]


def bed_groups(scenes, seeds, ratio: float) -> list[tuple[tuple, list[int]]]:
    """The cases (indices) that share each bed: same grain bins and seed, and wanted beds within
    ``ratio`` in volume of each other (greedy from the smallest; pure, deterministic).  A shared bed
    saves its settling; an oversized one costs every impact in it (``[bed] share_ratio``)."""
    by_key: dict[tuple, list[int]] = {}
    for k, sc in enumerate(scenes):
        by_key.setdefault((sc.grain_bins, seeds[k]), []).append(k)
    out = []
    for key, members in by_key.items():
        def volume(k):
            return scenes[k].bed_radius ** 2 * scenes[k].bed_depth
        group, smallest = [], None
        for k in sorted(members, key=lambda k: (volume(k), k)):
            if group and volume(k) > ratio * smallest:
                out.append((key, sorted(group)))
                group = []
            if not group:
                smallest = volume(k)
            group.append(k)
        out.append((key, sorted(group)))
    return out


# A campaign of more cases than this is refused before any is built (a 1000 x 1000 x 1000 sweep would hang the
# planner; a plan costs ~1 ms a case): split it into campaigns, or sweep fewer values.
MAX_CASES = 20_000
MIN_BED_GRAINS_DEEP = 2  # a fill shallower than this many of the level's largest grains is no granular bed
GRAIN_DENSITY_RANGE = (500.0, 20_000.0)  # kg/m^3 of one grain: from light porous ceramics to tungsten


def sweep_size(spec: Spec) -> int:
    """How many cases the spec's sweep makes (the product of its axes), computed without building them."""
    return len(spec.seeds) * len(spec.impactors) * len(spec.g_eff) * len(spec.v_c)


def check_sweep(spec: Spec) -> None:
    n = sweep_size(spec)
    if n > MAX_CASES:
        raise SpecError("sweep", f"{len(spec.impactors)} impactors x {len(spec.v_c)} v_c x {len(spec.g_eff)} g_eff x "
                        f"{len(spec.seeds)} seeds", f"makes {n:,} cases; at most {MAX_CASES:,} in one campaign "
                        "(split it, or sweep fewer values)", spec.source or None)


def check_scene(spec: Spec, case: Case, scene: Scene) -> None:
    """What no scene may be, whatever the level: each problem a SpecError naming the spec's key."""
    src = spec.source or None
    imp, cont, mat = case.impactor, case.container, case.material
    k = spec.impactors.index(imp) if imp in spec.impactors else 0
    lo, hi = GRAIN_DENSITY_RANGE
    if not lo <= mat.particle_density <= hi:
        raise SpecError("bed.material.bulk_density", mat.bulk_density,
                        f"with packing_fraction {mat.packing_fraction:g} gives grains of {mat.particle_density:,.0f} "
                        f"kg/m^3; a grain's density must be within {lo:,.0f}-{hi:,.0f} kg/m^3", src)
    if 2 * imp.radius + 2 * scene.d_max > cont.diameter:
        raise SpecError(f"sweep.impactor[{k}]", imp.id,
                        f"is {2 * imp.radius * 100:g} cm wide: it does not fit in the container {cont.id!r} "
                        f"({cont.diameter * 100:g} cm wide) with a grain ({scene.d_max * 1e3:.3g} mm) on each side", src)
    if scene.bed_radius < imp.radius + scene.d_max:
        raise SpecError("fidelity", f"{spec.fidelity} ({scene.fidelity})",
                        f"sizes a bed {scene.bed_radius * 100:.3g} cm in radius for {imp.id!r} of radius "
                        f"{imp.radius * 100:g} cm: no room for a grain beside it (raise [scene] wall_factor)", src)
    if cont.fill_depth < MIN_BED_GRAINS_DEEP * scene.d_max:
        raise SpecError("bed.container.fill_depth", cont.fill_depth,
                        f"is under {MIN_BED_GRAINS_DEEP} of the largest grains the level simulates "
                        f"({scene.d_max * 1e3:.3g} mm): no granular bed to impact", src)


def make_plan(spec: Spec, liggghts_version: str, case_list: list[Case] | None = None,
              fidelity: Fidelity | None = None, redo_of: dict[int, str] | None = None) -> Plan:
    """Expand a spec into beds and impacts (pure: the version is given, not looked up).

    A bed's folder name is its identity hash, which the impacts' decks refer to.
    ``case_list`` replaces the spec's product (benchmarks); ``fidelity`` replaces its
    level (redos with a larger domain); ``redo_of`` maps case index -> redone run.
    """
    name_of = Namer(liggghts_version)
    fid = fidelity or spec_fidelity(spec)
    if spec.full_width:
        fid = replace(fid, wall_factor=1e6)  # the container's own wall, whatever the level
    if case_list is None:
        check_sweep(spec)
    all_cases = list(case_list) if case_list is not None else cases(spec)
    scenes = [size_scene(c, fid) for c in all_cases]
    for c, sc in zip(all_cases, scenes):
        check_scene(spec, c, sc)
    beds, impacts = [], [None] * len(all_cases)
    for (bins, seed), members in bed_groups(scenes, [c.seed for c in all_cases], spec.bed_share_ratio):
        radius = max(scenes[k].bed_radius for k in members)
        depth = max(scenes[k].bed_depth for k in members)
        wall_real = any(scenes[k].wall_is_real for k in members)
        clearance = max(2 * all_cases[k].impactor.radius + all_cases[k].impactor.height + scenes[k].gap
                        for k in members) + 0.01
        bp = bed_params(spec, scenes[members[0]], radius, depth, wall_real, clearance, fid, seed,
                        impactor_radius=max(all_cases[k].impactor.radius for k in members),
                        crater_depth=max(scenes[k].predicted_depth for k in members))
        bdir = name_of(bp)
        for k in members:
            sc = replace(scenes[k], bed_radius=radius, bed_depth=depth, wall_is_real=wall_real,
                         n_grains=bp.n_grains_estimate,
                         impact_particle_steps=float(scenes[k].impact_steps) * bp.n_grains_estimate)
            ip = impact_params(spec, all_cases[k], sc, bp, bdir, fid)
            if redo_of and k in redo_of:
                ip = replace(ip, redo_of=redo_of[k])
            impacts[k] = PlannedImpact(all_cases[k], sc, ip)
        beds.append(PlannedBed(bp, tuple(members)))
    return Plan(spec=spec, beds=tuple(beds), impacts=tuple(impacts))


DOMAIN_FLAGS = {"domain-wall", "domain-bottom"}
# a halved step resolves a contact better but does not make it stiffer: an overlap flag is not redone
# this way (fast impacts are planned stiffer, contacts.stiffening; else ``[bed] youngs_modulus``)
STEP_FLAGS = {"timestep"}
REDO_DOMAIN_FACTOR = 1.5  # a domain-limited run is redone with wall (both sizings) and bottom margins 1.5x larger
REDO_STEP_FACTOR = 0.5  # a step-limited run is redone with half the step fraction


def redo_fidelity(fid: Fidelity, flags: set[str], wall_is_real: bool, bottom_is_real: bool) -> Fidelity | None:
    """The level a flagged run is redone at, or None when nothing can be enlarged or refined."""
    changes = {}
    if flags & DOMAIN_FLAGS and not (wall_is_real and bottom_is_real):
        changes["wall_factor"] = fid.wall_factor * REDO_DOMAIN_FACTOR
        changes["wall_depth_factor"] = fid.wall_depth_factor * REDO_DOMAIN_FACTOR
        changes["bottom_factor"] = fid.bottom_factor * REDO_DOMAIN_FACTOR
    if flags & STEP_FLAGS:
        changes["dt_fraction"] = fid.dt_fraction * REDO_STEP_FACTOR
    if not changes:
        return None
    return replace(fid, name=f"{fid.name}-redo", **changes)


def spec_fidelity(spec: Spec) -> Fidelity:
    """The spec's level with its [scene] overrides; an overridden level is named after them.

    An explicit ``wall_factor`` is the bed's radius (wall_factor R): the level's sizing from the
    predicted depth (``wall_depth_factor``) then applies only if the spec sets that too."""
    fid = FIDELITY[spec.fidelity]
    if not spec.scene:
        return fid
    name = fid.name + "[" + ",".join(f"{k}={number_label(v)}" for k, v in spec.scene) + "]"
    changes = dict(spec.scene)
    if "wall_factor" in changes:
        changes.setdefault("wall_depth_factor", 0.0)
    return replace(fid, name=name, **changes)


def redo_plans(spec: Spec, version: str, plan: Plan, flags_of: dict[int, tuple[str, set[str]]]) -> list[Plan]:
    """Plans that redo the flagged impacts of ``plan`` ({impact index: (run name, flags)}), one per variant."""
    fid = spec_fidelity(spec)
    variants: dict[Fidelity, list[int]] = {}
    for k, (name, flags) in sorted(flags_of.items()):
        sc = plan.impacts[k].scene
        f = redo_fidelity(fid, flags, sc.wall_is_real, sc.bottom_is_real)
        if f is not None:
            variants.setdefault(f, []).append(k)
    out = []
    for f, idx in variants.items():
        out.append(make_plan(spec, version, case_list=[plan.impacts[k].case for k in idx], fidelity=f,
                             redo_of={j: flags_of[k][0] for j, k in enumerate(idx)}))
    return out
