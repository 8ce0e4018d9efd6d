"""Campaign specs: TOML in SI units, validated completely before anything runs.

The contract (see README):

    name = "demo"                 # folder under runs/
    fidelity = "draft"            # a level of campaign.model.scene.FIDELITY: tiny is for the tests only
    [bed]
    material = "glass-beads"      # catalogue id, or an inline table of properties
    container = "pvc-bucket"      # catalogue id, or inline {diameter = 0.285, height = 0.38}
    seed = 1                      # one bed (or sweep.seed = [1, 2, 3]: replicate beds)
    pour_friction = 0.1           # optional: pour with this grain-grain friction, then restore the
                                  # material's (a denser bed, as the paper's rocking; absent: the
                                  # material's own preparation, a loose pour unless it is calibrated)
    youngs_modulus = 2e8          # optional: the grains' DEM modulus (Pa) instead of the material's,
                                  # for the bed and every impact alike (no stiffening of fast impacts)
    [sweep]                       # the full product of the axes
    impactor = ["bronze-sphere-1.9"]   # ids, or inline {shape, radius, mass, material}
    v_c = [0.5, 1.0, 2.0]         # m/s
    g_eff = [9.81]                # m/s^2
    seed = [1, 2, 3]              # optional: replicate beds, one per seed
    [scene]                       # optional: override the level's r_over_d, wall_factor,
    r_over_d = 9.0                # bottom_factor, dt_fraction, settle_ke, n_size_bins, mesh_level,
                                  # wall_depth_factor, stiffen_above (0: never stiffen fast impacts),
    sector = 90                   # a symmetric sector: 360 (whole), 180 or 90 degrees between frictionless planes
    refine_steps = 1              # local refinement: coarser zones beyond a cup of the level's grains
                                  # (refine_ratio <= 2, refine_radius_factor, refine_depth_factor: scene.Fidelity)
    settle_in_place = 1           # a refined bed's zones settle as the places they fill (0: as their grains)
    [run]                         # optional
    ranks_per_run = 1             # MPI ranks of each LIGGGHTS process (default: chosen by `run` from the
                                  # cores and what is ready; a batch job: 1)

Every error is a SpecError naming the key, the value and what is allowed.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import SpecError
from . import catalog
from .catalog import Container, Impactor, Material
from .scene import FIDELITY, SECTORS
from .validate import check_axis, check_choice, check_keys, check_number, check_string, check_table, check_where

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
ID_RE = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
TOP_KEYS = {"name", "fidelity", "description", "bed", "sweep", "run", "output", "scene"}
# [scene]: overrides of the fidelity level's choices, each within (lo, hi]
SCENE_RANGES = {"r_over_d": (1.0, 50.0), "wall_factor": (1.0, 20.0), "bottom_factor": (0.5, 20.0),
                "dt_fraction": (0.01, 0.5), "settle_ke": (1e-8, 1e-2), "wall_depth_factor": (0.0, 5.0),
                "stiffen_above": (0.0, 10.0), "refine_ratio": (1.0, 2.0), "refine_radius_factor": (0.0, 20.0),
                "refine_depth_factor": (0.0, 20.0), "settle_floor": (0.0, 1000.0), "settle_floor_after": (1.0, 100.0)}
SCENE_CLOSED = {"wall_depth_factor", "stiffen_above", "settle_floor"}  # keys whose range includes its low end (0: off)
SCENE_INT_RANGES = {"n_size_bins": (1, 12), "mesh_level": (1, 6), "refine_steps": (0, 3),
                    "settle_in_place": (0, 1)}  # integers in [lo, hi]
SCENE_CHOICES = {"sector": SECTORS}  # keys of a few allowed numbers
OUTPUT_KEYS = {"snapshot_interval"}
BED_KEYS = {"material", "container", "seed", "full_width", "pour_friction", "youngs_modulus", "share_ratio"}
# Cases of one grain size and seed share a bed while the largest bed they want holds at most this many times
# the grains of the smallest (bench/results/bed_sharing.md, the plan's estimates: 2 costs the shipped campaigns
# 17 % less than one bed for all and 13 % less than a bed each; 1.5 and 3 are the same within the estimates)
BED_SHARE_RATIO = 2.0
SWEEP_KEYS = {"impactor", "v_c", "g_eff", "seed"}
# a seed maps one to one onto LIGGGHTS' prime seeds below 2^31 (plan.primes_for) up to this
MAX_SEED = 500_000
SEED_RANGE = (0, MAX_SEED)
DEM_MODULUS_RANGE = (1e5, 1e11)  # Pa: the grains' DEM Young's modulus
RUN_KEYS = {"ranks_per_run", "max_retries", "hang_timeout", "redo_flagged", "max_core_hours", "max_disk_gb"}
# what `campaign run` starts unasked (more needs --yes): an evening of a laptop's two cores, a tenth of its disk
MAX_CORE_HOURS = 12.0
MAX_DISK_GB = 20.0

V_RANGE = (0.05, 10.0)  # m/s; the paper spans 0.4-7
G_RANGE = (0.2, 30.0)  # m/s^2; the paper spans ~0.05 g to g


@dataclass(frozen=True)
class RunOptions:
    ranks_per_run: int | None = None  # None: `run` chooses (run/schedule.py); a batch job runs 1
    max_retries: int = 2
    hang_timeout: float = 600.0  # s without log progress before a run is killed
    redo_flagged: bool = False
    max_core_hours: float = MAX_CORE_HOURS  # `run` refuses a campaign whose runs to do cost more, unless --yes
    max_disk_gb: float = MAX_DISK_GB  # likewise for the disk its runs to do fill (snapshots included)


@dataclass(frozen=True)
class Spec:
    name: str
    fidelity: str
    material: Material
    container: Container
    seeds: tuple[int, ...]  # replicate beds: one bed per seed, every impact on each
    impactors: tuple[Impactor, ...]
    v_c: tuple[float, ...]
    g_eff: tuple[float, ...]
    run: RunOptions = field(default_factory=RunOptions)
    snapshot_interval: float = 0.0  # s between VTK snapshots of impacts (0: none)
    full_width: bool = False  # the bed fills the container's real width (the real wall), whatever the level
    pour_friction: float | None = None  # grain-grain friction while the bed is poured (denser), then restored
    bed_share_ratio: float = BED_SHARE_RATIO  # cases share a bed while their wanted beds are within this in volume
    scene: tuple[tuple[str, float], ...] = ()  # [scene] overrides of the fidelity level, sorted by key
    modulus: str | None = None  # who states the DEM modulus (contacts.MODULUS): None the level, "material", "bed"
    description: str = ""
    source: str = ""  # the file it came from, for messages

    @property
    def seed(self) -> int:
        """The first seed (the only one unless ``sweep.seed`` replicates the beds)."""
        return self.seeds[0]


def _impactor_physics(m) -> tuple:
    """What an impactor is, whatever its id: two entries alike in this are one case run twice."""
    return (m.shape, m.radius, m.mass, m.material, m.height)


def _no_duplicates(key, values, source, ident=lambda v: v):
    seen = set()
    for v in values:
        k = ident(v)
        if k in seen:
            raise SpecError(key, v, "duplicate value in the sweep axis", source)
        seen.add(k)


# ------------------------------------------------------------------ inline entries

MATERIAL_FIELDS = {
    # key: (lo, hi, default or None if required, lo_open)
    "d_min": (1e-5, 0.02, None),
    "d_max": (1e-5, 0.02, None),
    "bulk_density": (100.0, 20000.0, None),
    "repose_deg": (0.0, 60.0, 25.0),
    "packing_fraction": (0.3, 0.74, 0.6),
    "youngs_modulus_real": (1e6, 1e12, 1e10),
    "youngs_modulus": (1e5, 1e11, catalog.DEM_YOUNGS_MODULUS),  # the DEM value (sets the time step)
    "poisson": (0.0, 0.5, 0.3),
    "restitution": (0.05, 1.0, 0.8),
    "friction": (0.0, 2.0, 0.4),
    "rolling_friction": (0.0, 1.0, 0.05),
}


def inline_material(key, t, source) -> Material:
    allowed = set(MATERIAL_FIELDS) | {"id", "name", "shape", "size_distribution", "rolling_model"}
    check_keys(key, t, allowed, source, required=("d_min", "d_max", "bulk_density"))
    vals = {}
    for k, (lo, hi, default) in MATERIAL_FIELDS.items():
        lo_open = k not in ("repose_deg", "poisson", "friction", "rolling_friction")
        vals[k] = check_number(f"{key}.{k}", t[k], lo, hi, source, lo_open=lo_open) if k in t else default
    if vals["d_min"] > vals["d_max"]:
        raise SpecError(f"{key}.d_min", vals["d_min"], f"must not exceed {key}.d_max = {vals['d_max']:g}", source)
    dist = check_choice(f"{key}.size_distribution", t.get("size_distribution", "uniform"), {"uniform", "bimodal"}, source)
    rolling_model = check_choice(f"{key}.rolling_model", t.get("rolling_model", "cdt"), catalog.ROLLING_MODELS, source)
    shape = check_string(f"{key}.shape", t.get("shape", "sphere"), ID_RE, "lower-case letters, digits, '-', '_', '.'", source)
    mid = t.get("id")
    if mid is None:
        mid = f"custom-{vals['d_min'] * 1e3:g}-{vals['d_max'] * 1e3:g}mm-{vals['bulk_density']:g}"
    mid = check_string(f"{key}.id", mid, ID_RE, "lower-case letters, digits, '-', '_', '.' (at most 64)", source)
    name = t.get("name", mid)
    check_string(f"{key}.name", name, re.compile(r"^[A-Za-z0-9 _.,()/-]{1,80}$"), "letters, digits, spaces and _.,()/- (at most 80)", source)
    return Material(id=mid, name=name, size_distribution=dist, shape=shape, rolling_model=rolling_model, **vals)


def _inline_container(key, t, source) -> Container:
    allowed = {"id", "name", "diameter", "height", "fill_depth", "wall_thickness", "material"}
    check_keys(key, t, allowed, source, required=("diameter", "height"))
    diameter = check_number(f"{key}.diameter", t["diameter"], 0.01, 5.0, source)
    height = check_number(f"{key}.height", t["height"], 0.01, 5.0, source)
    fill = check_number(f"{key}.fill_depth", t.get("fill_depth", 0.9 * height), 0.005, height, source)
    wall = check_number(f"{key}.wall_thickness", t.get("wall_thickness", 0.003), 0.0, 0.1, source, lo_open=False)
    solid = check_choice(f"{key}.material", t.get("material", "pvc"), catalog.SOLIDS, source)
    cid = t.get("id", f"custom-{diameter * 100:g}x{height * 100:g}cm")
    cid = check_string(f"{key}.id", cid, ID_RE, "lower-case letters, digits, '-', '_', '.' (at most 64)", source)
    name = t.get("name", cid)
    check_string(f"{key}.name", name, re.compile(r"^[A-Za-z0-9 _.,()/-]{1,80}$"), "letters, digits, spaces and _.,()/- (at most 80)", source)
    return Container(id=cid, name=name, diameter=diameter, height=height, wall_thickness=wall,
                     material=solid, fill_depth=fill)


def _inline_impactor(key, t, source) -> Impactor:
    allowed = {"id", "shape", "radius", "mass", "material", "height"}
    check_keys(key, t, allowed, source, required=("shape", "radius", "mass", "material"))
    shape = check_choice(f"{key}.shape", t["shape"], {"sphere", "disk"}, source)
    radius = check_number(f"{key}.radius", t["radius"], 0.001, 0.2, source)
    mass = check_number(f"{key}.mass", t["mass"], 1e-4, 50.0, source)
    solid = check_choice(f"{key}.material", t["material"], catalog.SOLIDS, source)
    height = 0.0
    if shape == "disk":
        if "height" not in t:
            raise SpecError(f"{key}.height", None, "missing (required for a disk)", source)
        height = check_number(f"{key}.height", t["height"], 0.0005, 4 * radius, source)
    elif "height" in t:
        raise SpecError(f"{key}.height", t["height"], "only a disk has a height", source)
    iid = t.get("id", f"custom-{shape}-r{radius * 100:g}cm-m{mass * 1000:g}g")
    iid = check_string(f"{key}.id", iid, ID_RE, "lower-case letters, digits, '-', '_', '.' (at most 64)", source)
    imp = Impactor(id=iid, shape=shape, radius=radius, mass=mass, material=solid, height=height)
    if not 50.0 <= imp.density <= 30000.0:
        raise SpecError(f"{key}.mass", mass, f"gives density {imp.density:.4g} kg/m^3; allowed 50-30000 kg/m^3", source)
    return imp


def entry(key, value, table, inline, source):
    """A catalogue entry by id, or an inline table (whose id may not be one of the catalogue's)."""
    if isinstance(value, str):
        if value not in table:

            near = difflib.get_close_matches(value, list(table), n=1, cutoff=0.6)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise SpecError(key, value, f"unknown id; {hint}allowed: " + ", ".join(sorted(table)) + ", or an inline table",
                            source)
        return table[value]
    if isinstance(value, dict):
        entry = inline(key, value, source)
        if entry.id in table:
            raise SpecError(f"{key}.id", entry.id, "is a catalogue id: an inline entry takes an id of its own "
                            f"(or name the catalogue's entry as \"{entry.id}\")", source)
        return entry
    raise SpecError(key, value, "must be a catalogue id (string) or an inline table", source)


# ------------------------------------------------------------------ the spec

def parse_spec(data: dict, source: str = "") -> Spec:
    """Validate a spec already parsed from TOML (a dict)."""
    src = check_where(source)
    check_table("", data, src)
    check_keys("", data, TOP_KEYS, src, required=("name", "bed", "sweep"))
    name = check_string("name", data["name"], NAME_RE,
                   "letters, digits, '_', '.', '-', starting with a letter or digit, at most 64", src)
    fidelity = check_choice("fidelity", data.get("fidelity", "draft"), FIDELITY, src)
    description = data.get("description", "")
    if not isinstance(description, str) or len(description) > 2000:
        raise SpecError("description", description, "a string of at most 2000 characters", src)

    bed = check_table("bed", data["bed"], src)
    check_keys("bed", bed, BED_KEYS, src, required=("material", "container"))
    material = entry("bed.material", bed["material"], catalog.MATERIALS, inline_material, src)
    container = entry("bed.container", bed["container"], catalog.CONTAINERS, _inline_container, src)
    full_width = _bool("bed.full_width", bed.get("full_width", False), src)
    # who states the DEM modulus (contacts.simulated_material decides with it): [bed] youngs_modulus, else an
    # inline material that gives one or a catalogue entry with its own (not the default), else the level
    modulus = None
    if (isinstance(bed["material"], dict) and "youngs_modulus" in bed["material"]) \
            or material.youngs_modulus != catalog.DEM_YOUNGS_MODULUS:
        modulus = "material"
    if "youngs_modulus" in bed:
        material = replace(material, youngs_modulus=check_number("bed.youngs_modulus", bed["youngs_modulus"],
                                                                 *DEM_MODULUS_RANGE, src))
        modulus = "bed"
    pour_friction = None  # (None: the material's own preparation, campaign.plan.bed_params)
    if "pour_friction" in bed:
        pour_friction = check_number("bed.pour_friction", bed["pour_friction"], 0.0, material.friction, src, lo_open=False)

    share_ratio = check_number("bed.share_ratio", bed.get("share_ratio", BED_SHARE_RATIO), 1.0, 1e12, src, lo_open=False)

    sweep = check_table("sweep", data["sweep"], src)
    check_keys("sweep", sweep, SWEEP_KEYS, src, required=("impactor", "v_c"))
    imp_vals = check_axis("sweep.impactor", sweep["impactor"], src)
    impactors = tuple(
        entry(f"sweep.impactor[{i}]", v, catalog.IMPACTORS, _inline_impactor, src) for i, v in enumerate(imp_vals)
    )
    _no_duplicates("sweep.impactor", impactors, src, ident=lambda m: m.id)
    _no_duplicates("sweep.impactor", impactors, src, ident=_impactor_physics)  # a catalogue entry and its twin
    v_c = tuple(
        check_number(f"sweep.v_c[{i}]", v, *V_RANGE, src) for i, v in enumerate(check_axis("sweep.v_c", sweep["v_c"], src))
    )
    _no_duplicates("sweep.v_c", v_c, src)
    g_eff = tuple(
        check_number(f"sweep.g_eff[{i}]", v, *G_RANGE, src)
        for i, v in enumerate(check_axis("sweep.g_eff", sweep.get("g_eff", [9.81]), src))
    )
    _no_duplicates("sweep.g_eff", g_eff, src)
    if "seed" in sweep and "seed" in bed:
        raise SpecError("sweep.seed", sweep["seed"], "give the seed in one place: bed.seed (one bed) or sweep.seed "
                        "(replicate beds), not both", src)
    if "seed" in sweep:
        seeds = tuple(check_number(f"sweep.seed[{i}]", v, *SEED_RANGE, src, lo_open=False, integer=True)
                      for i, v in enumerate(check_axis("sweep.seed", sweep["seed"], src)))
        _no_duplicates("sweep.seed", seeds, src)
    else:
        seeds = (check_number("bed.seed", bed.get("seed", 1), *SEED_RANGE, src, lo_open=False, integer=True),)

    run = check_table("run", data.get("run", {}), src)
    check_keys("run", run, RUN_KEYS, src)
    options = RunOptions(
        ranks_per_run=(None if run.get("ranks_per_run") is None else
                       check_number("run.ranks_per_run", run["ranks_per_run"], 1, 1024, src, lo_open=False, integer=True)),
        max_retries=check_number("run.max_retries", run.get("max_retries", 2), 0, 10, src, lo_open=False, integer=True),
        hang_timeout=check_number("run.hang_timeout", run.get("hang_timeout", 600.0), 1.0, 86400.0, src),
        redo_flagged=_bool("run.redo_flagged", run.get("redo_flagged", False), src),
        max_core_hours=check_number("run.max_core_hours", run.get("max_core_hours", MAX_CORE_HOURS), 0.0, 1e9, src),
        max_disk_gb=check_number("run.max_disk_gb", run.get("max_disk_gb", MAX_DISK_GB), 0.0, 1e9, src),
    )
    scene = scene_overrides(check_table("scene", data.get("scene", {}), src), src)
    output = check_table("output", data.get("output", {}), src)
    check_keys("output", output, OUTPUT_KEYS, src)
    snap = output.get("snapshot_interval", 0.0)
    if isinstance(snap, bool) or snap != 0:
        snap = check_number("output.snapshot_interval", snap, 1e-5, 1.0, src)
    return Spec(name=name, fidelity=fidelity, material=material, container=container, seeds=seeds,
                impactors=impactors, v_c=v_c, g_eff=g_eff, run=options, snapshot_interval=float(snap), full_width=full_width,
                pour_friction=pour_friction, bed_share_ratio=float(share_ratio), scene=scene,
                modulus=modulus,
                description=description, source=source)


def scene_overrides(table: dict, source=None) -> tuple[tuple[str, float], ...]:
    """Validated [scene] overrides of a fidelity level, sorted by key (a spec's, or a command's --scene)."""
    check_keys("scene", table, set(SCENE_RANGES) | set(SCENE_INT_RANGES) | set(SCENE_CHOICES), source)
    return tuple(sorted((k, scene_value(k, v, source)) for k, v in table.items()))


def scene_value(key: str, value, source=None):
    """One [scene] override, validated: within its range, or one of its few allowed numbers."""
    if key in SCENE_CHOICES:
        allowed = SCENE_CHOICES[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) not in allowed:
            raise SpecError(f"scene.{key}", value, "allowed: " + ", ".join(f"{a:g}" for a in allowed), source)
        return float(value)
    if key in SCENE_RANGES:
        return check_number(f"scene.{key}", value, *SCENE_RANGES[key], source, lo_open=key not in SCENE_CLOSED)
    return check_number(f"scene.{key}", value, *SCENE_INT_RANGES[key], source, lo_open=False, integer=True)


def _bool(key, value, source):
    if not isinstance(value, bool):
        raise SpecError(key, value, "must be true or false", source)
    return value


MAX_SPEC_BYTES = 1 << 20  # a spec is a page of TOML; a larger file is not one


def load_spec(path) -> Spec:
    """Read and validate a spec file; every problem is a SpecError naming the file.  Only a regular file of at most
    ``MAX_SPEC_BYTES`` is read (a FIFO or /dev/zero would be read for ever); a UTF-8 byte-order mark is allowed."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SpecError("spec", Path(path).name, "file not found", str(path)) from None
    except OSError as exc:
        raise SpecError("spec", Path(path).name, f"cannot be read: {exc}", str(path)) from None
    if not stat.S_ISREG(st.st_mode):
        raise SpecError("spec", Path(path).name, "is not a regular file (a spec is a TOML file)", str(path))
    if st.st_size > MAX_SPEC_BYTES:
        raise SpecError("spec", Path(path).name, f"is {st.st_size:,} bytes; a spec has at most {MAX_SPEC_BYTES:,}", str(path))
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SPEC_BYTES + 1)
        text = raw.decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError("spec", Path(path).name, f"cannot be read: {exc}", str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", Path(path).name, f"is not valid TOML: {exc}", str(path)) from None
    except RecursionError:
        raise SpecError("spec", Path(path).name, "nests arrays or tables too deeply to be a spec", str(path)) from None
    return parse_spec(data, source=str(path))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('\\', '\\\\').replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, int):
        return str(v)
    raise SpecError("spec_toml", repr(v), "a bool, string, number or list of them")


def spec_toml(data: dict, header: str = "") -> str:
    """A spec as TOML text (the inverse of ``tomllib.loads`` for what a spec holds: scalars, lists, and
    tables nested to any depth, e.g. ``[bed.material]``), a header of comment lines first.  What it
    writes parses back to ``data`` (tests/test_bench_rows.py)."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()]

    def table(prefix: str, items: dict) -> None:
        scalars = [f"{k} = {_toml_value(v)}" for k, v in items.items() if not isinstance(v, dict)]
        if prefix and (scalars or not any(isinstance(v, dict) for v in items.values())):
            lines.extend(["", f"[{prefix}]"])
        lines.extend(scalars)
        for k, v in items.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines) + "\n"
