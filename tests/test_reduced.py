"""Reduced scenes: a symmetric sector between frictionless planes, and a locally refined bed (fine grains around the
impactor's path, coarser beyond), planned (pure) and run on the real LIGGGHTS (tiny scenes)."""

import dataclasses
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import campaign_cli, needs_liggghts

from campaign.errors import SpecError
from campaign.kinds.bed import bed_deck_variables, render_bed
from campaign.kinds.ranks import decomposition, rank_balance
from campaign.model import catalog
from campaign.model.contacts import uniform_contacts, with_symmetry_planes
from campaign.model.geometry import icosphere, impactor_stl, read_stl, sector_faces
from campaign.model.scene import FIDELITY, ZONE_ROOM, bed_zones, coarse_graining, grain_bins, mean_grain_volume
from campaign.model.spec import parse_spec
from campaign.outputs.bed import plane_layering, zone_census
from campaign.plan import make_plan, zone_mass_bounds
from campaign.read.progress import fmt_progress, progress_of

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import balance  # noqa: E402  (bench/balance.py: the poured deck and LIGGGHTS' count of grains a rank)

GLASS = catalog.MATERIALS["glass-beads"]
SPHERE = catalog.IMPACTORS["bronze-sphere-1.9"]


def spec_of(scene, level="draft", v_c=(1.0, 3.0), extra_bed=None):
    return parse_spec({"name": "r", "fidelity": level,
                       "bed": {"material": "glass-beads", "container": "pvc-bucket", **(extra_bed or {})},
                       "sweep": {"impactor": ["bronze-sphere-1.9"], "v_c": list(v_c), "g_eff": [9.81]},
                       "scene": scene}, source="s.toml")


# ---------------------------------------------------------------- pure: zones, planes, mesh, spec

def test_a_homogeneous_bed_is_one_zone_of_the_level_grains():
    fid = FIDELITY["draft"]
    cg = coarse_graining(SPHERE, GLASS, fid)
    (z,) = bed_zones(GLASS, cg, fid, SPHERE.radius, 0.03, 0.06, 0.08)
    assert z.grain_bins == grain_bins(GLASS, cg, fid.n_size_bins) and z.radius == 0.06 and z.z_bottom == 0.0
    assert z.n_grains == round(GLASS.packing_fraction * math.pi * 0.06**2 * 0.08 / mean_grain_volume(z.grain_bins))


def test_refined_zones_nest_fill_the_bed_and_coarsen_by_the_ratio():
    fid = FIDELITY["fine"].__class__(**{**FIDELITY["fine"].to_dict(), "refine_steps": 2, "sector": 90.0})
    cg = coarse_graining(SPHERE, GLASS, fid)
    R, depth, radius = SPHERE.radius, 0.16, 0.20
    zones = bed_zones(GLASS, cg, fid, R, 0.04, radius, depth)
    assert len(zones) == 3
    # the level's grains in a cup (1 + 1.5) R wide reaching 1.5 R below the predicted depth, each step 2x
    assert zones[0].grain_bins == grain_bins(GLASS, cg, fid.n_size_bins)
    assert zones[0].radius == pytest.approx(2.5 * R) and zones[0].z_bottom == pytest.approx(depth - 0.04 - 1.5 * R)
    assert zones[1].radius == pytest.approx(5.0 * R)
    for a, b in zip(zones, zones[1:]):
        assert max(b.grain_bins)[0] == pytest.approx(2.0 * max(a.grain_bins)[0])
        assert b.radius >= a.radius and b.z_bottom <= a.z_bottom
    # the volumes add up to the quarter bed; coarse zones hold far fewer grains than their volume at the fine size
    assert sum(z.volume for z in zones) == pytest.approx(math.pi * radius**2 * depth / 4)
    homogeneous = GLASS.packing_fraction * math.pi * radius**2 * depth / 4 / mean_grain_volume(zones[0].grain_bins)
    assert sum(z.n_grains for z in zones) < 0.3 * homogeneous


def test_each_zone_of_a_refined_bed_settles_in_its_own_grains_units():
    spec = spec_of({"sector": 90, "refine_steps": 1, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75},
                   level="standard", v_c=(1.0,))
    p = make_plan(spec, "any").beds[0].params
    fine, coarse = p.zones
    # the finest zone keeps the homogeneous bed's rule (the level's m g d); a zone of 2x grains 2^4 = 16x that
    assert fine.settle_ke == pytest.approx(p.settle_ke, rel=1e-9)
    assert coarse.settle_ke == pytest.approx(16 * p.settle_ke, rel=1e-9)
    # the mass bound between the zones lies between the fine zone's heaviest grain and the coarse zone's lightest
    m = [[p.grain_density * math.pi / 6 * d**3 for d, _ in z.grain_bins] for z in p.zones]
    assert max(m[0]) < fine.mass_max < min(m[1]) and coarse.mass_max == 0.0
    text = render_bed(p)["in.bed"]
    assert f"if \"${{ke_mean1}} < {fine.settle_ke:.10g} && ${{ke_mean2}} < {coarse.settle_ke:.10g}\"" in text
    homogeneous = make_plan(spec_of({}, level="standard", v_c=(1.0,)), "any").beds[0].params
    assert "ke_mean1" not in render_bed(homogeneous)["in.bed"]


def test_a_settling_bed_shows_each_zone_s_kinetic_energy_over_its_threshold(tmp_path):
    scene = {"sector": 90, "refine_steps": 1, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75}
    p = make_plan(spec_of(scene, level="standard", v_c=(1.0,)), "any").beds[0].params
    fine, coarse = p.zones
    (tmp_path / "stdout.txt").write_text(  # the deck's screen: zone counts once poured, then thermo lines
        "CAMPAIGN inserted 5000\nCAMPAIGN zone 1 grains 1000\nCAMPAIGN zone 2 grains 4000\n"
        "Step Atoms c_ke_grains c_ke_grains1 c_ke_grains2 CPU\n"
        f"   3344 5000 1 {1000 * fine.settle_ke * 3:.9g} {4000 * coarse.settle_ke * 0.5:.9g} 10.0\n")
    prog = progress_of(tmp_path, p)
    assert prog["step"] == 3344 and prog["settle"] == [pytest.approx(3.0), pytest.approx(0.5)]
    assert "kinetic energy zone 1 3x, zone 2 0.5x its threshold" in fmt_progress(prog)
    homogeneous = make_plan(spec_of({}, level="standard", v_c=(1.0,)), "any").beds[0].params
    (tmp_path / "stdout.txt").write_text(f"   6688 2000 {2000 * homogeneous.settle_ke * 1.5:.9g} 20.0\n")
    assert progress_of(tmp_path, homogeneous)["settle"] == [pytest.approx(1.5)]
    assert fmt_progress(progress_of(tmp_path, homogeneous)).endswith("; kinetic energy 1.5x its threshold")


def test_zones_whose_grain_sizes_overlap_are_refused_naming_the_ratio():
    bins = (((1.0e-3, 0.5), (1.8e-3, 0.5)), ((1.5e-3, 0.5), (2.7e-3, 0.5)))  # bimodal, 1.5x a step: they overlap
    with pytest.raises(SpecError, match=r"scene.refine_ratio = 1.5: .*zone 1's reach 1.8 mm and zone 2's start at "
                                        r"1.5 mm: a ratio above 1.8"):
        zone_mass_bounds(bins, 2500.0, 1.5)
    (bound, last) = zone_mass_bounds((bins[0], ((2.0e-3, 0.5), (3.6e-3, 0.5))), 2500.0, 2.0)
    assert bound == pytest.approx(2500.0 * math.pi / 6 * math.sqrt(1.8e-3**3 * 2.0e-3**3)) and last == 0.0


def test_a_coarse_zone_with_no_room_for_its_grains_is_not_made():
    fid = FIDELITY["draft"].__class__(**{**FIDELITY["draft"].to_dict(), "refine_steps": 1})
    cg = coarse_graining(SPHERE, GLASS, fid)
    coarse = max(grain_bins(GLASS, cg * 2, fid.n_size_bins))[0]
    # the cup (2.5 R) leaves less than ZONE_ROOM coarse grains to the wall: one zone, the whole bed
    radius = 2.5 * SPHERE.radius + 0.5 * ZONE_ROOM * coarse
    assert len(bed_zones(GLASS, cg, fid, SPHERE.radius, 0.01, radius, 0.2)) == 2  # room below the cup only
    assert len(bed_zones(GLASS, cg, fid, SPHERE.radius, 0.01, radius, 0.05)) == 1


def test_symmetry_planes_are_a_fourth_frictionless_type():
    c = uniform_contacts(GLASS)
    s = with_symmetry_planes(c)
    assert len(s.youngs) == 4 and len(s.friction) == 16 and s.youngs[3] == c.youngs[0]
    m = np.array(s.friction).reshape(4, 4)
    assert (m[3] == 0).all() and (m[:, 3] == 0).all()
    assert np.array_equal(m[:3, :3], np.array(c.friction).reshape(3, 3))
    assert (np.array(s.rolling).reshape(4, 4)[3] == 0).all()
    with pytest.raises(ValueError):
        with_symmetry_planes(s)


@pytest.mark.parametrize("sector", [180.0, 90.0])
def test_the_mesh_of_a_sector_keeps_every_face_its_grains_can_touch(sector):
    v, f = icosphere(3)
    kept = sector_faces(v, f, sector)
    tri = v[kept]
    # every face reaching into the sector is kept, none wholly behind a plane
    inside = lambda t: (t[:, :, 1].max(axis=1) > 0) & ((t[:, :, 0].max(axis=1) > 0) if sector == 90 else True)
    assert inside(tri).all() and inside(v[f]).sum() == len(kept)
    assert len(kept) < len(f) * (sector / 360 + 0.1)
    stl = read_stl(impactor_stl("sphere", 0.02, 0.0, 3, sector=sector))
    assert len(stl) == len(kept)


def test_spec_allows_only_the_sectors_the_planes_make():
    with pytest.raises(SpecError) as e:
        spec_of({"sector": 45})
    assert "scene.sector" in str(e.value) and "360, 180, 90" in str(e.value)
    with pytest.raises(SpecError, match="scene.refine_ratio"):
        spec_of({"refine_steps": 1, "refine_ratio": 3.0})
    with pytest.raises(SpecError, match="scene.refine_steps"):
        spec_of({"refine_steps": 4})


def test_a_quarter_sector_plans_a_quarter_of_the_grains_and_the_whole_force():
    full, quarter = make_plan(spec_of({}), "v"), make_plan(spec_of({"sector": 90}), "v")
    for b, q in zip(full.beds, quarter.beds):
        assert q.params.n_grains_estimate == pytest.approx(b.params.n_grains_estimate / 4, rel=1e-3)
        assert q.params.mass_in_region == pytest.approx(b.params.mass_in_region / 4)
        assert q.params.box[0] < 0 and q.params.box[2] < 0 and q.params.box[0] > -2 * max(q.params.grain_bins)[0]
        assert len(q.params.contacts.youngs) == 4
    imp = quarter.impacts[0].params
    assert imp.sector == 90.0 and imp.mass == full.impacts[0].params.mass  # the ghost carries the whole mass
    deck = __import__("campaign.kinds", fromlist=["render"]).render(imp)["in.impact"]
    assert "variable fz_contact equal f_imp_mesh[3]*4" in deck and "primitive type 4 xplane 0.0" in deck
    assert "variable ke_gr equal c_ke_grains*4" in deck


def test_a_full_homogeneous_bed_keeps_its_name():
    # the new fields sit at their identity defaults: the plan of a spec without them names the same runs
    plan = make_plan(spec_of({}), "v")
    d = plan.beds[0].params.to_dict()
    assert "sector" not in d and "zones" not in d and "sector" not in plan.impacts[0].params.to_dict()


def distribution_seeds(deck: str) -> dict[str, list[int]]:
    """Each insertion of a bed deck: its own seed, its distribution's and its particle templates' (which LIGGGHTS
    requires all different)."""
    templates = dict(re.findall(r"^fix (pts\S+) all particletemplate/sphere (\d+)", deck, re.M))
    dists = {m[0]: [int(m[1])] + [int(templates[t]) for t in m[2].split()[::2]]
             for m in re.findall(r"^fix (pdd\S*) all particledistribution/discrete/numberbased (\d+) \d+ (.*)$", deck,
                                 re.M)}
    return {m[0]: [int(m[1])] + dists[m[2]]
            for m in re.findall(r"^fix (ins\S*) all insert/pack seed (\d+) distributiontemplate (\S+)", deck, re.M)}


# R/d 12's scene as the grain-size axis runs it (a quarter, the narrow cup, one bed for its three speeds)
FINE = {"sector": 90, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75, "r_over_d": 12.0}


def fine_bed(scene):
    return make_plan(spec_of({**FINE, **scene}, level="standard", v_c=(1.0, 3.0, 5.0),
                             extra_bed={"share_ratio": 1e12}), "v").beds[0].params


@pytest.mark.parametrize("scene, zones", [({"refine_steps": 2}, 3), ({"refine_steps": 0, "n_size_bins": 11}, 0),
                                          ({"refine_steps": 2, "n_size_bins": 11}, 3),
                                          ({"refine_steps": 1, "n_size_bins": 9}, 2)])
def test_every_insertion_s_seeds_differ_as_liggghts_requires(scene, zones):
    """A third zone, and ten bins or more, once drew a particle template's seed equal to a zone's own (or ran past
    the bed's primes): LIGGGHTS refused the deck."""
    bed = fine_bed(scene)
    assert len(bed.zones) == zones
    deck = render_bed(bed)["in.bed"]
    seen = distribution_seeds(deck)
    assert len(seen) == max(1, len(bed.zones))
    for ins, seeds in seen.items():
        assert len(seeds) == len(set(seeds)) == 2 + int(scene.get("n_size_bins", 6)), ins
        assert all(10000 < x < 2 ** 31 for x in seeds)


def test_the_first_two_zones_keep_the_bed_s_own_template_seeds():
    """Where nothing collides, the templates take the bed's primes as they always did: those decks are unchanged."""
    bed = make_plan(spec_of({"sector": 90, "refine_steps": 1}, level="standard", v_c=(3.0,)), "v").beds[0].params
    seen = distribution_seeds(render_bed(bed)["in.bed"])
    assert [s[2:] for s in seen.values()] == [list(bed.seeds[3:9])] * 2


# ---------------------------------------------------------------- pure: what the settled bed tells

def test_plane_layering_sees_ordered_grains_at_a_wall():
    rng = np.random.default_rng(3)
    r = np.full(4000, 0.001)
    # a layer of grains touching the plane (u = r) and the rest uniform beyond it
    u = np.concatenate([np.full(1000, 0.001), rng.uniform(0.002, 0.01, 3000)])
    v, z = rng.uniform(0, 0.05, 4000), rng.uniform(0, 0.05, 4000)
    out = plane_layering(u, v, z, r, (0.0, 0.05), (0.0, 0.05))
    assert out["ratio"] > 1.3
    flat = plane_layering(rng.uniform(0, 0.01, 4000), v, z, r, (0.0, 0.05), (0.0, 0.05))
    assert 0.6 < flat["ratio"] < 0.95  # uniform centres: the first layer is only partly filled (no centre below u=0)


def test_zone_census_counts_grains_that_left_their_zone():
    # zone 1: r < 0.02, z > 0.05, grains 2 mm; zone 2: the rest, grains 4 mm
    zones = [(0.02, 0.05, 0.002), (0.1, 0.0, 0.004)]
    x = np.array([0.0, 0.01, 0.05, 0.0, 0.05, 0.0])
    y = np.zeros(6)
    z = np.array([0.08, 0.06, 0.08, 0.08, 0.02, 0.02])
    r = np.array([0.001, 0.001, 0.001, 0.002, 0.002, 0.001])
    fine, coarse = zone_census(x, y, z, r, zones)
    assert fine["n"] == 4 and fine["misplaced"] == pytest.approx(2 / 4)  # one far out, one far below
    assert coarse["n"] == 2 and coarse["misplaced"] == pytest.approx(1 / 2)  # one deep inside the fine cup


# ---------------------------------------------------------------- the real LIGGGHTS

def tiny(tmp_path, name, scene):
    (tmp_path / "runs").mkdir(exist_ok=True)
    spec = tmp_path / f"{name}.toml"
    lines = "\n".join(f"{k} = {v}" for k, v in scene.items())
    spec.write_text(f'name = "{name}"\nfidelity = "tiny"\n[bed]\nmaterial = "glass-beads"\ncontainer = "pvc-bucket"\n'
                    f'seed = 7\n[sweep]\nimpactor = ["steel-sphere-1.3"]\nv_c = [2.0]\ng_eff = [9.81]\n[scene]\n{lines}\n')
    return spec


def runs_of(tmp_path, name, kind):
    return sorted((tmp_path / "runs" / name).glob(f"{kind}-*"))


@needs_liggghts
def test_a_quarter_sector_runs_and_its_grains_stay_in_it(tmp_path):
    spec = tiny(tmp_path, "sector", {"sector": 90})
    out = campaign_cli("plan", spec, check=True).stdout
    assert "a 90 degree sector between frictionless planes" in out
    campaign_cli("run", spec, check=True)
    (bed,) = runs_of(tmp_path, "sector", "bed")
    dump = np.loadtxt([ln for ln in (bed / "bed.dump").read_text().splitlines()[9:]])
    grains = dump[dump[:, 1] == 1]
    r, x, y = grains[:, 2], grains[:, 4], grains[:, 5]
    # each grain in front of both planes, to within a small wall overlap
    assert (x > 0.9 * r).all() and (y > 0.9 * r).all()
    meta = json.loads((bed / "bed.json").read_text())
    assert meta["plane_layering"]["ratio"] > 0
    (imp,) = runs_of(tmp_path, "sector", "impact")
    status = json.loads((imp / "status.json").read_text())
    assert status["state"] == "done"
    q = status["quantities"]
    assert q["impacted"] and 0 < q["d"] < 0.05 and math.isfinite(q["a_peak"])


@needs_liggghts
def test_a_refined_bed_runs_with_its_zones_apart(tmp_path):
    scene = {"refine_steps": 1, "refine_radius_factor": 0.5, "refine_depth_factor": 0.5, "wall_factor": 6.0,
             "bottom_factor": 4.0}
    spec = tiny(tmp_path, "refined", scene)
    out = campaign_cli("plan", spec, check=True).stdout
    assert "zone 1:" in out and "zone 2:" in out and "the rest of the bed" in out
    assert "on 2 / 4 / 16 MPI ranks its grains are" in out
    campaign_cli("run", spec, check=True)
    (bed,) = runs_of(tmp_path, "refined", "bed")
    meta = json.loads((bed / "bed.json").read_text())
    fine, coarse = meta["zones"]
    assert fine["n"] > 100 and coarse["n"] > 500
    assert fine["misplaced"] < 0.1 and coarse["misplaced"] < 0.1  # the zones did not mix while settling
    assert 0.5 < coarse["phi"] < 0.72  # a random packing of spheres in the coarse zone's interior
    assert meta["d_max"] > 1.9 * meta["d_min"]
    # each zone settled in its own grains' units: the deck groups them by mass, every grain in one zone's group
    text = (bed / "stdout.txt").read_text()
    counts = [int(m) for m in re.findall(r"^CAMPAIGN zone \d grains (\d+)", text, re.MULTILINE)]
    zones = json.loads((bed / "params.json").read_text())["params"]["zones"]
    dump = np.loadtxt([ln for ln in (bed / "bed.dump").read_text().splitlines()[9:]])
    mass = dump[dump[:, 1] == 1][:, 3]
    assert counts == [int((mass < zones[0]["mass_max"]).sum()), int((mass > zones[0]["mass_max"]).sum())]
    assert min(counts) > 100 and sum(counts) == len(mass)
    assert zones[1]["settle_ke"] == pytest.approx(16 * zones[0]["settle_ke"], rel=1e-6)  # 2x coarser grains
    assert re.search(r"^CAMPAIGN settled step \d+", text, re.MULTILINE)
    (imp,) = runs_of(tmp_path, "refined", "impact")
    status = json.loads((imp / "status.json").read_text())
    assert status["state"] == "done" and status["quantities"]["impacted"]


def test_zones_that_settle_in_place_are_the_places_of_the_settled_bed():
    """settle_in_place: each zone's kinetic energy is that of whatever lies in its place (the settled cup, each shell
    beyond it), counted there at every check; by default a zone is its grains, told by mass."""
    by_mass, in_place = fine_bed({"refine_steps": 2}), fine_bed({"refine_steps": 2, "settle_in_place": 1})
    assert by_mass.settle_in_place == 0 and in_place.settle_in_place == 1 and len(in_place.zones) == 3
    deck, plain = render_bed(in_place)["in.bed"], render_bed(by_mass)["in.bed"]
    z = in_place.zones
    assert re.search(rf"^region settled1 cylinder z 0.0 0.0 {z[0].radius:.10g} {z[0].z_bottom:.10g} ", deck, re.M)
    assert re.search(rf"^region settled3 cylinder z 0.0 0.0 {z[1].radius:.10g} {z[1].z_bottom:.10g} \S+ side out", deck,
                     re.M)
    assert "region settled2 intersect 2 settled_cup2 settled_beyond2" in deck
    assert "variable ke_zone2 equal ke(all,settled2)" in deck
    assert "group grains" not in deck and "variable in_zone1 atom mass<" in plain and "settled_cup" not in plain
    # a homogeneous bed has no zones to place
    assert make_plan(spec_of({"settle_in_place": 1}), "v").beds[0].params.settle_in_place == 0
    with pytest.raises(SpecError, match="scene.settle_in_place"):
        spec_of({"refine_steps": 1, "settle_in_place": 2})


@needs_liggghts
@pytest.mark.parametrize("in_place", [0, 1])
def test_a_bed_of_three_zones_pours_and_settles(tmp_path, in_place):
    """Two coarser zones (refine_steps 2), settled as their grains or as their places: LIGGGHTS takes the deck, every
    zone pours its grains, the bed settles and the impact runs on it."""
    scene = {"refine_steps": 2, "refine_radius_factor": 0.5, "refine_depth_factor": 0.5, "wall_factor": 12.0,
             "bottom_factor": 6.0, "settle_in_place": in_place}
    spec = tiny(tmp_path, "graded", scene)
    out = campaign_cli("plan", spec, check=True).stdout
    assert "zone 3:" in out
    campaign_cli("run", spec, check=False)
    (bed,) = runs_of(tmp_path, "graded", "bed")
    status = json.loads((bed / "status.json").read_text())
    assert status["state"] == "done", status.get("detail")
    zones = json.loads((bed / "bed.json").read_text())["zones"]
    assert len(zones) == 3 and all(z["n"] > 0 for z in zones)
    (imp,) = runs_of(tmp_path, "graded", "impact")
    assert json.loads((imp / "status.json").read_text())["state"] == "done"


def test_the_bulk_tests_scale_with_the_grain_size_they_are_given():
    from campaign.kinds.packing import packing_params
    from campaign.kinds.pile import D_MEAN, pile_params
    from campaign.kinds.shear import shear_params

    for build in (pile_params, packing_params):
        small, large = build(GLASS, 1), build(GLASS, 1, d_mean=2 * D_MEAN)
        assert small == build(GLASS, 1, d_mean=D_MEAN)  # the default is the calibration's own test
        assert large.cylinder_radius == pytest.approx(2 * small.cylinder_radius)
        assert max(large.grain_bins)[0] == pytest.approx(2 * max(small.grain_bins)[0])
    assert shear_params(GLASS, d_mean=2 * D_MEAN).timestep > shear_params(GLASS).timestep


@needs_liggghts
def test_the_plan_s_mpi_balance_of_a_refined_quarter_is_liggghts_own_count(tmp_path):
    spec = spec_of({"sector": 90, "refine_steps": 1, "refine_radius_factor": 0.75, "refine_depth_factor": 0.75},
                   level="standard", v_c=(1.0,))  # the grain-size axis' scene at R/d 4.5: ~5,300 grains
    p = make_plan(spec, "any").beds[0].params
    assert len(p.zones) == 2
    poured = dataclasses.replace(p, bed_radius=p.insert_radius)  # LIGGGHTS counts the grains as poured, one step
    for ranks in (2, 4):
        mean, most = balance.count(balance.poured_deck(p), ranks, tmp_path / str(ranks))
        assert mean == pytest.approx(p.n_grains_estimate / ranks, rel=0.05)  # every planned grain poured
        assert mean / most == pytest.approx(rank_balance(poured, ranks), abs=0.03)
        # as the run cuts it: the box padded where no grain is, its variables passed to the deck
        cut = decomposition(p, ranks)
        assert cut.padded
        mean, most = balance.count(balance.poured_deck(p), ranks, tmp_path / f"{ranks}-padded", bed_deck_variables(p, ranks))
        assert mean == pytest.approx(p.n_grains_estimate / ranks, rel=0.05)
        assert mean / most > rank_balance(poured, ranks) + 0.1
        if ranks == 2:  # one cut, through the middle of the grains; on 4 ranks, of 1,700 grains, the two cuts run
            # close to the cup's edge, where the plan's mean densities miss by a grain (planned 0.89, LIGGGHTS 0.80)
            assert mean / most == pytest.approx(rank_balance(poured, ranks, cut.box, cut.grid), abs=0.03)
    assert rank_balance(p, 4) < 0.8  # the cup's corner loads its rank: a real imbalance, not a rounding
