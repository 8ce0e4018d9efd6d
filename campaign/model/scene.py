"""The scene model: from a case and a fidelity level, the smallest scene that answers it.

Pure functions only.  A *case* is what the user asked for (impactor, material,
container, v_c, g_eff); a *scene* is what LIGGGHTS simulates for it (grain sizes,
bed radius and depth, time step, duration, output) and what that costs.

Predictions used for sizing come from the paper (Goldman & Umbanhowar 2008):

* penetration depth, Eq. (dscale): d = C1 v_c sqrt(R rho_s/(g rho_g)) + C2 (rho_s/rho_g)^0.59 R^0.75,
  with C1, C2 fitted to Fig. 2 (bronze R = 1.91 cm into glass beads, slope 0.0189 s,
  intercept 0.0185 m): C1 = 0.204, C2 = 0.150 m^0.25;
* plateau collision time, Eq. (t0scaling): t_0 = K (rho_s/rho_g)^(1/4) sqrt(R/g), K = 1.05
  from Fig. 8 (0.045 s for the nylon series, 0.075 s for steel R = 1.98 cm at g).

rho_g is the bulk density of the medium (Table I), as in the paper.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass

from .catalog import SOLIDS, Container, Impactor, Material
from .contacts import impactor_modulus, simulated_material
from .paper import depth_scaling, t0_scaling

# Above this impact speed (m/s) draft and above stiffen an impact's contacts (contacts.stiffening).  From the
# overlaps measured at 2e8 Pa (Fig. 2's sphere, draft, smallest grain radius; limit 15 %): at most 8.1 %
# (glass-beads, the demo) and 9.2 % (glass-beads-bulk) up to 3 m/s; above it they grow faster than Hertz's
# v^0.8: 10.2 / 12.7 % (glass-beads) and 10.7 / 20.3 % (glass-beads-bulk) at 4 / 5 m/s.
STIFFEN_ABOVE = 3.0
# The wider and deeper beds of standard and above overlap more at a speed (the ladder, Fig. 2's sphere into
# glass-beads at standard, 2e8 Pa, seeds 1 / 2): 8.8 / 4.3 % at 1 m/s, 12.6 / 5.4 % at 2, 16.0 / 9.6 % at 3 m/s
# (flagged), against draft's 3.7 / 3.3, 6.4 / 5.4, 7.5 / 8.2 %; so they stiffen from 2 m/s ((3/2)^2 = 2.25x
# at 3 m/s: ~E^(-0.42) brings 16.0 % to ~11 %).
STIFFEN_ABOVE_WIDE = 2.0


@dataclass(frozen=True)
class Fidelity:
    """A named level of the scene model: every choice that trades cost for accuracy."""

    name: str
    r_over_d: float  # impactor radius / mean model grain diameter (sets coarse-graining)
    n_size_bins: int  # polydispersity: grain diameters uniform over the range, in this many bins
    wall_factor: float  # bed radius = wall_factor * R (or the real wall if narrower)
    bottom_factor: float  # bed depth = predicted d + bottom_factor * R (or the real fill)
    dt_fraction: float  # time step = this fraction of min(Rayleigh, Hertz grain-grain, Hertz grain-impactor)
    settle_ke: float  # bed settled when mean grain KE < settle_ke * m_grain g d_grain
    mesh_level: int  # icosphere subdivisions of the sphere's surface mesh
    output_interval: float  # s, impactor history sampling (force averaged over the interval)
    duration_factor: float  # time cap = fall through the gap + duration_factor * predicted t_0
    rest_time: float  # s, stop once the impactor has been at rest this long
    rest_speed_fraction: float  # at rest: |v_z| < max(0.01 m/s, this * v_c)
    description: str
    active_radius_factor: float = 0.0  # freeze grains beyond this * R from the axis (0: none)
    wall_depth_factor: float = 0.0  # and the impactor-wall gap at least this * the predicted depth (0: R only)
    active_depth_factor: float = 0.0  # freeze grains deeper than predicted d + this * R (0: none)
    youngs_modulus: float = 0.0  # Pa: the grains' DEM modulus at this level (0: the material's), see contacts.simulated_material
    stiffen_above: float = 0.0  # m/s: faster impacts run with contacts stiffened as v_c^2 (0: never), see contacts.stiffening
    for_tests: bool = False  # a level for the tests only: its numbers are no results (plan, status and results say so)
    # A symmetric sector of the axisymmetric scene (degrees, one of SECTORS): 180 keeps y >= 0, 90 keeps x, y >= 0,
    # between frictionless planes through the impactor's axis (the whole impactor's force reconstructed).
    sector: float = 360.0
    # Local refinement (0: a homogeneous bed): the level's grains in a cup around the impactor's path, of radius
    # (1 + refine_radius_factor) R and reaching refine_depth_factor R below the predicted depth, then this many
    # zones of grains refine_ratio (<= 2) times coarser a step, each cup refine_ratio times wider and deeper.
    refine_steps: int = 0
    refine_ratio: float = 2.0
    # The floor of a rolling model whose grains at rest never come below the threshold (the catalogue beads' cdt
    # stirs a bed at rest: bench/results/settle_floor.md): a bed still settling past settle_floor_after x its minimum
    # settling steps is settled once below settle_floor x its threshold (0: never; a bed settled by its threshold
    # before then is the same bed, step for step, as without it).
    settle_floor: float = 0.0
    settle_floor_after: float = 4.0
    # A refined bed's zones settle as the places they fill (1: the settled cup and the shells beyond it, whatever
    # grains lie there), not as their grains wherever they lie (0: told by mass). A few fine grains that bounce out of
    # the cup during the pour and rattle on the coarse surface far from the impactor's path then count against the
    # coarse zone's threshold, not the cup's (R/d 12's graded bed: 2.5 % of the fine grains held 94 % of their
    # kinetic energy; docs/scene-model.md).
    settle_in_place: int = 0
    refine_radius_factor: float = 1.5
    refine_depth_factor: float = 1.5


    def to_dict(self) -> dict:
        return asdict(self)


def base_level(name) -> Fidelity | None:
    """The catalogue level a (possibly overridden or redone) level's name comes from: "tiny[r_over_d=3]-redo" is
    tiny's; None for a name of no level."""
    return FIDELITY.get(re.split(r"[\[-]", str(name or ""), maxsplit=1)[0])


def test_level_note(name) -> str | None:
    """What a plan, a status and the results say of a level for the tests only (None for any other)."""
    level = base_level(name)
    if level is None or not level.for_tests:
        return None
    return (f"level {name} is for the tests only ({level.description.removeprefix('tests only: ')}): its d and t_c "
            "are off by tens of per cent or more against the converged scene, so its numbers are no results (draft "
            "is the laptop level)")

FIDELITY: dict[str, Fidelity] = {
    f.name: f
    for f in [
        Fidelity(
            name="tiny", r_over_d=2.0, n_size_bins=2, wall_factor=2.0, bottom_factor=1.0,
            dt_fraction=0.25, settle_ke=3e-4, mesh_level=2, output_interval=2e-4,
            duration_factor=2.5, rest_time=0.005, rest_speed_fraction=0.03,
            description="tests only: ~1,000 grains, R/d = 2, wall at 2R; answers are qualitative",
            for_tests=True,
        ),
        Fidelity(
            name="draft", r_over_d=4.5, n_size_bins=6, wall_factor=3.0, bottom_factor=2.0,
            dt_fraction=0.25, settle_ke=1e-6, mesh_level=4, output_interval=1e-4,
            duration_factor=3.0, rest_time=0.01, rest_speed_fraction=0.02,
            description="laptop level: R/d = 4.5, wall at 3R and at least 0.6 x the predicted depth from the impactor, bottom 2R below the predicted depth, dt = 0.25 T_min, settled to 1e-6 m g d, 2e8 Pa, 6 size bins, 5120 mesh faces",
            wall_depth_factor=0.6,
            youngs_modulus=2e8, stiffen_above=STIFFEN_ABOVE,
        ),
        Fidelity(
            name="standard", r_over_d=4.5, n_size_bins=6, wall_factor=4.5, bottom_factor=3.0,
            dt_fraction=0.25, settle_ke=1e-6, mesh_level=4, output_interval=1e-4,
            duration_factor=3.0, rest_time=0.015, rest_speed_fraction=0.02,
            description="workstation level: draft's grains (R/d = 4.5) and time step in the domain the convergence study priced within ~2 % in d: wall at 4.5R and 0.9 x the predicted depth, bottom 3R below it",
            wall_depth_factor=0.9,
            youngs_modulus=2e8, stiffen_above=STIFFEN_ABOVE_WIDE,
        ),
        Fidelity(
            name="fine", r_over_d=6.0, n_size_bins=6, wall_factor=4.5, bottom_factor=3.0,
            dt_fraction=0.15, settle_ke=1e-6, mesh_level=4, output_interval=1e-4,
            duration_factor=3.0, rest_time=0.015, rest_speed_fraction=0.02,
            description="standard's domain with finer grains (R/d = 6, an axis that does not converge in reach): wall at 4.5R and 0.9 x the predicted depth, bottom 3R, dt = 0.15 T_min",
            wall_depth_factor=0.9,
            youngs_modulus=2e8, stiffen_above=STIFFEN_ABOVE_WIDE,
        ),
        Fidelity(
            name="reference", r_over_d=6.5, n_size_bins=6, wall_factor=5.0, bottom_factor=3.0,
            dt_fraction=0.15, settle_ke=1e-6, mesh_level=4, output_interval=1e-4,
            duration_factor=3.0, rest_time=0.02, rest_speed_fraction=0.02,
            description="the finest level that runs on 2 cores (~250k grains); not the converged reference scene of bench/convergence.py",
            wall_depth_factor=1.0,
            youngs_modulus=2e8, stiffen_above=STIFFEN_ABOVE_WIDE,
        ),
        Fidelity(
            name="cluster", r_over_d=9.0, n_size_bins=6, wall_factor=6.0, bottom_factor=3.5,
            dt_fraction=0.1, settle_ke=1e-6, mesh_level=4, output_interval=5e-5,
            duration_factor=3.5, rest_time=0.02, rest_speed_fraction=0.02,
            description="cluster level: R/d = 9, wall at 6R, bottom 3.5R, dt = 0.1 T_min (~1M grains)",
            wall_depth_factor=1.0,
            youngs_modulus=2e8, stiffen_above=STIFFEN_ABOVE_WIDE,
        ),
    ]
}


SECTORS = (360.0, 180.0, 90.0)  # the sectors a scene may be cut to, in degrees (planes x = 0 and y = 0)


def sector_fraction(sector: float) -> float:
    """The share of the full bed a sector holds (1, 1/2, 1/4)."""
    return float(sector) / 360.0


@dataclass(frozen=True)
class Zone:
    """A zone of one grain size of a refined bed: the grains of ``grain_bins`` inside the cup of ``radius`` reaching
    down to height ``z_bottom`` of the settled bed, less the cups inside it (the outermost: the rest of the bed)."""

    grain_bins: tuple  # ((diameter m, number fraction), ...)
    radius: float  # of its cup (the bed's for the outermost)
    z_bottom: float  # its cup's bottom above the floor (0: the floor)
    volume: float  # m^3 of settled bed in the zone (within the sector)
    n_grains: int


ZONE_ROOM = 3.0  # a coarser zone is at least this many of its largest grains wide and deep (else no zone)


def bed_zones(material: Material, cg: float, fid: Fidelity, radius: float, crater_depth: float, bed_radius: float,
              bed_depth: float) -> tuple[Zone, ...]:
    """The zones of a bed, finest first (pure): one zone of the level's grains for a homogeneous bed, else nested cups
    around the path of an impactor of ``radius`` that reaches ``crater_depth`` (the predicted depth), each step
    ``fid.refine_ratio`` coarser; a cup that fills the bed ends the refinement."""
    frac = sector_fraction(fid.sector)
    cups = []
    for k in range(fid.refine_steps):
        r = (1.0 + fid.refine_radius_factor) * radius * fid.refine_ratio**k
        z = bed_depth - (crater_depth + fid.refine_depth_factor * radius) * fid.refine_ratio**k
        # the next zone's grains need room beside and below the cup: else the cup takes the bed to its wall or floor
        room = ZONE_ROOM * max(grain_bins(material, cg * fid.refine_ratio ** (k + 1), fid.n_size_bins))[0]
        r = bed_radius if r > bed_radius - room else r
        z = 0.0 if z < room else z
        cups.append((r, z))
        if r >= bed_radius and z <= 0.0:
            break
    if not cups or cups[-1] != (bed_radius, 0.0):
        cups.append((bed_radius, 0.0))
    if len(cups) == 1:  # homogeneous: the count as beds were always estimated (their names hold it)
        bins = grain_bins(material, cg, fid.n_size_bins)
        n = int(round(material.packing_fraction * math.pi * bed_radius**2 * bed_depth * frac / mean_grain_volume(bins)))
        return (Zone(grain_bins=bins, radius=bed_radius, z_bottom=0.0, volume=math.pi * bed_radius**2 * bed_depth * frac,
                     n_grains=n),)
    out, inner = [], 0.0
    for k, (r, z) in enumerate(cups):
        cup = math.pi * r**2 * (bed_depth - z) * frac
        bins = grain_bins(material, cg * fid.refine_ratio**k, fid.n_size_bins)
        volume = cup - inner
        inner = cup
        out.append(Zone(grain_bins=bins, radius=r, z_bottom=z, volume=volume,
                        n_grains=int(round(material.packing_fraction * volume / mean_grain_volume(bins)))))
    return tuple(out)


@dataclass(frozen=True)
class Case:
    """One point of a campaign: what the user asked for."""

    impactor: Impactor
    material: Material
    container: Container
    v_c: float
    g_eff: float
    seed: int = 1  # of the bed it impacts (replicate beds differ only in it)
    modulus: str | None = None  # who states the DEM modulus: None the level, "material" or "bed" (contacts.MODULUS)


# ---------------------------------------------------------------- predictions

def density_ratio(impactor: Impactor, material: Material) -> float:
    return impactor.density / material.bulk_density


def predicted_depth(impactor: Impactor, material: Material, v_c: float, g: float) -> float:
    """The paper's Eq. (dscale) with C1, C2 fitted to its Fig. 2 (m)."""
    return depth_scaling(v_c, impactor.radius, density_ratio(impactor, material), g)


def predicted_t0(impactor: Impactor, material: Material, g: float) -> float:
    """The paper's t_0 ~ (rho_s/rho_g)^(1/4) sqrt(R/g), prefactor from Fig. 8 (s)."""
    return t0_scaling(impactor.radius, density_ratio(impactor, material), g)


# ---------------------------------------------------------------- grains

def coarse_graining(impactor: Impactor, material: Material, fid: Fidelity) -> float:
    """Factor on the real grain diameters so that R / d_mean = fid.r_over_d (never below 1)."""
    return max(1.0, impactor.radius / (fid.r_over_d * material.d_mean))


def grain_bins(material: Material, cg: float, n_bins: int) -> tuple[tuple[float, float], ...]:
    """Model grain diameters and their *number* fractions.

    Uniform in diameter over [d_min, d_max] * cg, discretised at bin centres;
    bimodal materials get their two sizes in equal numbers.  Mono-sized
    materials get one bin.
    """
    lo, hi = material.d_min * cg, material.d_max * cg
    if material.size_distribution == "bimodal":
        return ((lo, 0.5), (hi, 0.5))
    if hi <= lo * 1.0001 or n_bins <= 1:
        return ((0.5 * (lo + hi), 1.0),)
    width = (hi - lo) / n_bins
    return tuple((lo + (k + 0.5) * width, 1.0 / n_bins) for k in range(n_bins))


def mean_grain_volume(bins) -> float:
    return sum(f * math.pi / 6.0 * d**3 for d, f in bins)


# ---------------------------------------------------------------- contact times

def shear_modulus(E: float, nu: float) -> float:
    return E / (2.0 * (1.0 + nu))


def rayleigh_time(radius: float, density: float, E: float, nu: float) -> float:
    """Rayleigh wave time of a grain (the usual DEM step bound)."""
    return math.pi * radius * math.sqrt(density / shear_modulus(E, nu)) / (0.1631 * nu + 0.8766)


def round_step(dt: float) -> float:
    """A time step as the deck writes it: 3 significant figures, rounded (still within its fraction)."""
    return float(f"{dt:.2e}")


def rayleigh_step(material: Material, d_min: float, fraction: float, density: float | None = None) -> float:
    """The one step rule of a run with no impactor (beds, bulk tests): ``fraction`` of the Rayleigh time of the
    smallest grain (``density``: the grains', default the material's particle density), rounded."""
    rho = material.particle_density if density is None else density
    return round_step(fraction * rayleigh_time(d_min / 2, rho, material.youngs_modulus, material.poisson))


def hertz_time(m1, r1, E1, nu1, m2, r2, E2, nu2, v) -> float:
    """Duration of a Hertz collision at normal speed v; m2/r2 may be inf (a wall or huge body)."""
    m_eff = m1 if math.isinf(m2) else m1 * m2 / (m1 + m2)
    r_eff = r1 if math.isinf(r2) else r1 * r2 / (r1 + r2)
    E_eff = 1.0 / ((1 - nu1**2) / E1 + (1 - nu2**2) / E2)
    return 2.87 * (m_eff**2 / (r_eff * E_eff**2 * v)) ** 0.2


# ---------------------------------------------------------------- the scene

@dataclass(frozen=True)
class Scene:
    fidelity: str
    coarse_graining: float
    grain_bins: tuple  # ((diameter m, number fraction), ...)
    d_mean: float
    d_min: float
    d_max: float
    grain_density: float
    bed_radius: float
    bed_depth: float
    wall_is_real: bool  # the container is narrower than the scene would need
    bottom_is_real: bool  # the fill is shallower than the scene would need
    n_grains: int
    timestep: float  # the impact's
    rayleigh_time: float  # the impact's (its contacts may be stiffer than the bed's: stiffening)
    rayleigh_time_bed: float  # the bed's, at the level's modulus
    stiffening: float  # factor on the impact's moduli over the bed's (contacts.stiffening)
    hertz_time_gg: float
    hertz_time_gi: float
    dt_fraction: float
    skin: float
    gap: float  # sphere's lowest point starts this far above the free surface
    v_start: float  # speed at the start so that it reaches v_c at the surface
    duration_cap: float
    output_every: int  # steps between history samples
    predicted_depth: float
    predicted_t0: float
    impact_steps: int  # steps at the cap
    impact_particle_steps: float

    def to_dict(self) -> dict:
        d = asdict(self)
        d["grain_bins"] = [list(b) for b in self.grain_bins]
        return d


def size_scene(case: Case, fid: Fidelity) -> Scene:
    """Derive the scene of one case at one fidelity level (pure)."""
    imp, mat, cont = case.impactor, case.material, case.container
    R = imp.radius
    cg = coarse_graining(imp, mat, fid)
    bins = grain_bins(mat, cg, fid.n_size_bins)
    diams = [d for d, _ in bins]
    d_min, d_max = min(diams), max(diams)
    d_mean = sum(d * f for d, f in bins)
    rho_p = mat.particle_density

    d_pred = predicted_depth(imp, mat, case.v_c, case.g_eff)
    t0_pred = predicted_t0(imp, mat, case.g_eff)
    # wide enough for the impactor and for how deep it goes: the wall is felt well before the depth
    # reaches the gap (bench/results/convergence.md, the radius study)
    want_radius = max(fid.wall_factor * R, R + fid.wall_depth_factor * d_pred) + d_max
    bed_radius = min(cont.radius, want_radius)
    # depth is measured to the impactor's lowest point: the margin is below that point
    want_depth = d_pred + fid.bottom_factor * R
    bed_depth = min(cont.fill_depth, want_depth)
    zones = bed_zones(mat, cg, fid, R, d_pred, bed_radius, bed_depth)
    n_grains = sum(z.n_grains for z in zones)

    mat_bed = simulated_material(mat, fid, None, case.modulus)
    mat_impact = simulated_material(mat, fid, case.v_c, case.modulus)
    stiffening = mat_impact.youngs_modulus / mat_bed.youngs_modulus
    E_g, nu_g = mat_impact.youngs_modulus, mat.poisson

    solid = SOLIDS[imp.material]
    E_i = impactor_modulus(solid, mat_impact)
    m_small = rho_p * math.pi / 6 * d_min**3
    t_r = rayleigh_time(d_min / 2, rho_p, E_g, nu_g)
    t_r_bed = rayleigh_time(d_min / 2, rho_p, mat_bed.youngs_modulus, nu_g)
    v_rel = max(case.v_c, 0.1)
    t_gg = hertz_time(m_small, d_min / 2, E_g, nu_g, m_small, d_min / 2, E_g, nu_g, v_rel)
    r_imp = math.inf if imp.shape == "disk" else R
    t_gi = hertz_time(m_small, d_min / 2, E_g, nu_g, imp.mass, r_imp, E_i, solid.poisson, v_rel)
    dt = round_step(fid.dt_fraction * min(t_r, t_gg, t_gi))

    gap = min(d_max, START_FALL[imp.shape] * case.v_c**2 / (2 * case.g_eff))
    v_start = math.sqrt(case.v_c**2 - 2 * case.g_eff * gap)
    t_fall = gap / max(v_start, 1e-9) if v_start > 0 else math.sqrt(2 * gap / case.g_eff)
    duration = t_fall + fid.duration_factor * t0_pred
    output_every = max(1, int(round(fid.output_interval / dt)))
    steps = int(math.ceil(duration / dt))
    return Scene(
        fidelity=fid.name, coarse_graining=cg, grain_bins=bins, d_mean=d_mean, d_min=d_min, d_max=d_max,
        grain_density=rho_p, bed_radius=bed_radius, bed_depth=bed_depth,
        wall_is_real=cont.radius < want_radius, bottom_is_real=cont.fill_depth < want_depth,
        n_grains=n_grains, timestep=dt, rayleigh_time=t_r, rayleigh_time_bed=t_r_bed,
        stiffening=stiffening, hertz_time_gg=t_gg, hertz_time_gi=t_gi,
        dt_fraction=fid.dt_fraction, skin=0.5 * d_mean, gap=gap, v_start=v_start,
        duration_cap=duration, output_every=output_every, predicted_depth=d_pred, predicted_t0=t0_pred,
        impact_steps=steps, impact_particle_steps=float(steps) * n_grains,
    )


# How high an impactor starts (its gap over the mean free surface): a grain diameter d_max, so that it starts clear of
# the proudest grains, but at most this fraction of the height v_c^2 / 2g it could fall to reach v_c (the rest of v_c
# is its speed at the start).  A sphere uses 0.9: with 0.5 (the rule before) a steel R = 4.0 cm sphere at 0.5 m/s
# started 6.4 mm above the mean surface of its 7-11 mm draft grains, overlapped one at creation (the grains' kinetic
# energy 1.5 J at the first output, 1.5x all the impact supplies: flagged `energy-rise`); with 0.9 it starts d_max up
# whenever v_c >= sqrt(2 g d_max / 0.9) (0.34 m/s over 5.1 mm grains, 0.49 m/s over 10.7 mm).  A disk keeps 0.5: the
# runner starts its face above the highest grain under it anyway (``outputs.bed.disk_start``).
START_FALL = {"sphere": 0.9, "disk": 0.5}


def settle_estimate(bed_depth: float, g: float, insert_fraction: float, packing: float) -> float:
    """Simulated time to settle a poured bed: the fall of the top of the insertion column, twice."""
    column = bed_depth * packing / insert_fraction
    return 2.0 * math.sqrt(2.0 * column / g) + 0.1
