import math

import pytest

from campaign.errors import SpecError
from campaign.model.spec import load_spec, parse_spec

BASE = {
    "name": "t",
    "fidelity": "draft",
    "bed": {"material": "glass-beads", "container": "pvc-bucket", "seed": 1},
    "sweep": {"impactor": ["bronze-sphere-1.9"], "v_c": [1.0, 2.0], "g_eff": [9.81]},
}


def spec_with(**changes):
    import copy

    d = copy.deepcopy(BASE)
    for path, value in changes.items():
        keys = path.split("__")
        node = d
        for k in keys[:-1]:
            node = node[k]
        if value is DELETE:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return d


DELETE = object()


def test_demo_spec_loads():
    from pathlib import Path

    s = load_spec(Path(__file__).resolve().parent.parent / "campaigns" / "demo.toml")
    assert s.name == "demo" and s.fidelity == "draft"
    assert s.material.id == "glass-beads" and s.container.id == "pvc-bucket"
    assert len(s.v_c) == 4 and min(s.v_c) == 0.5 and max(s.v_c) == 2.0
    assert s.impactors[0].radius == 0.0191
    from campaign.plan import make_plan

    assert len(make_plan(s, "unknown").beds) == 1  # a first result in minutes: one bed, its four impacts


def test_base_parses():
    s = parse_spec(spec_with())
    assert s.v_c == (1.0, 2.0) and s.g_eff == (9.81,)


@pytest.mark.parametrize("changes,key,words", [
    ({"colour": "red"}, "colour", "unknown key"),
    ({"bed__grain": 1}, "bed.grain", "unknown key"),
    ({"fidelity": "ultra"}, "fidelity", "allowed: cluster, draft, fine, reference, standard, tiny"),
    ({"bed__material": "sand"}, "bed.material", "unknown id; allowed: aluminum-shot"),
    ({"bed__container": 3}, "bed.container", "catalogue id"),
    ({"sweep__v_c": []}, "sweep.v_c", "empty sweep"),
    ({"sweep__v_c": [1.0, -2.0]}, "sweep.v_c[1]", "out of range"),
    ({"sweep__v_c": [0.0]}, "sweep.v_c[0]", "out of range"),
    ({"sweep__v_c": [math.nan]}, "sweep.v_c[0]", "finite"),
    ({"sweep__v_c": [math.inf]}, "sweep.v_c[0]", "finite"),
    ({"sweep__v_c": ["fast"]}, "sweep.v_c[0]", "a number"),
    ({"sweep__v_c": [True]}, "sweep.v_c[0]", "a number"),
    ({"sweep__v_c": [1.0, 1.0]}, "sweep.v_c", "duplicate"),
    ({"sweep__v_c": [50.0]}, "sweep.v_c[0]", "(0.05, 10]"),
    ({"sweep__g_eff": [100.0]}, "sweep.g_eff[0]", "out of range"),
    ({"sweep__g_eff": [0.0]}, "sweep.g_eff[0]", "out of range"),
    ({"sweep__impactor": ["bronze-sphere-1.9", "bronze-sphere-1.9"]}, "sweep.impactor", "duplicate"),
    ({"sweep__impactor": []}, "sweep.impactor", "empty sweep"),
    ({"sweep__impactor": ["unobtainium"]}, "sweep.impactor[0]", "unknown id"),
    ({"name": "a b"}, "name", "letters, digits"),
    ({"name": "x\nshell rm -rf /"}, "name", "letters, digits"),
    ({"name": "${x}"}, "name", "letters, digits"),
    ({"bed__seed": -1}, "bed.seed", "out of range"),
    ({"bed__seed": 1.5}, "bed.seed", "an integer"),
    ({"bed": DELETE}, "bed", "missing"),
    ({"sweep__v_c": DELETE}, "sweep.v_c", "missing"),
    ({"run": {"ranks_per_run": 0}}, "run.ranks_per_run", "out of range"),
    ({"run": {"threads": 2}}, "run.threads", "unknown key"),
    ({"scene": {"grains": 3}}, "scene.grains",
     "allowed: bottom_factor, dt_fraction, mesh_level, n_size_bins, r_over_d, refine_depth_factor, refine_radius_factor, "
     "refine_ratio, refine_steps, sector, settle_floor, settle_floor_after, settle_in_place, settle_ke, stiffen_above, "
     "wall_depth_factor, wall_factor"),
    ({"scene": {"n_size_bins": 2.5}}, "scene.n_size_bins", "an integer in [1, 12]"),
    ({"scene": {"mesh_level": 9}}, "scene.mesh_level", "out of range"),
    ({"bed__youngs_modulus": 1e13}, "bed.youngs_modulus", "out of range"),
    ({"scene": {"r_over_d": 0.5}}, "scene.r_over_d", "(1, 50]"),
    ({"scene": {"dt_fraction": 0.9}}, "scene.dt_fraction", "out of range"),
    ({"bed__pour_friction": 0.6}, "bed.pour_friction", "[0, 0.5]"),
    ({"bed__pour_friction": -0.1}, "bed.pour_friction", "out of range"),
    ({"bed__pour_friction": "low"}, "bed.pour_friction", "a number"),
    ({"bed__share_ratio": 0.5}, "bed.share_ratio", "[1, 1e+12]"),
])
def test_bad_specs_name_key_value_and_allowed(changes, key, words):
    with pytest.raises(SpecError) as err:
        parse_spec(spec_with(**changes), source="spec.toml")
    msg = str(err.value)
    assert err.value.key == key, msg
    assert msg.startswith(f"spec.toml: {key} = "), msg
    assert words in msg, msg


def test_inline_entries():
    s = parse_spec(spec_with(
        bed__material={"d_min": 1e-3, "d_max": 2e-3, "bulk_density": 1500.0, "friction": 0.5},
        bed__container={"diameter": 0.2, "height": 0.3},
        sweep__impactor=[{"shape": "sphere", "radius": 0.0191, "mass": 0.201, "material": "bronze"}],
    ))
    assert s.material.friction == 0.5 and s.material.packing_fraction == 0.6
    assert s.container.radius == pytest.approx(0.1) and s.container.fill_depth == pytest.approx(0.27)
    assert s.impactors[0].density == pytest.approx(0.201 / (4 / 3 * math.pi * 0.0191**3))


@pytest.mark.parametrize("entry,key", [
    ({"shape": "cube", "radius": 0.01, "mass": 0.1, "material": "steel"}, "sweep.impactor[0].shape"),
    ({"shape": "sphere", "radius": 0.01, "mass": 0.1}, "sweep.impactor[0].material"),
    ({"shape": "sphere", "radius": -0.01, "mass": 0.1, "material": "steel"}, "sweep.impactor[0].radius"),
    ({"shape": "sphere", "radius": 0.01, "mass": 100.0, "material": "steel"}, "sweep.impactor[0].mass"),
    ({"shape": "disk", "radius": 0.01, "mass": 0.01, "material": "bronze"}, "sweep.impactor[0].height"),
    ({"shape": "sphere", "radius": 0.01, "mass": 0.01, "material": "bronze", "height": 0.01}, "sweep.impactor[0].height"),
    ({"shape": "sphere", "radius": 0.01, "mass": 0.01, "material": "bronze", "id": "a#b"}, "sweep.impactor[0].id"),
    ({"shape": "sphere", "radius": 0.01, "mass": 1e-4 * 1.0001, "material": "bronze"}, "sweep.impactor[0].mass"),
])
def test_bad_inline_impactors(entry, key):
    with pytest.raises(SpecError) as err:
        parse_spec(spec_with(sweep__impactor=[entry]))
    assert err.value.key == key, str(err.value)


def test_inline_material_sets_the_dem_modulus_and_its_step():
    from campaign.model.scene import FIDELITY
    from campaign.plan import make_plan

    level = FIDELITY["draft"].youngs_modulus
    base = {"d_min": 1e-3, "d_max": 2e-3, "bulk_density": 1500.0}
    soft = parse_spec(spec_with(bed__material=base))
    stiff = parse_spec(spec_with(bed__material={**base, "youngs_modulus": 20 * level}))
    default = parse_spec(spec_with(bed__material={**base, "youngs_modulus": 5e7}))  # the catalogue default, stated
    assert _bed_modulus(soft) == level  # unstated: the level's
    assert _bed_modulus(stiff) == 20 * level  # stated: kept
    assert _bed_modulus(default) == 5e7 and default.modulus == "material"  # stated, even at 5e7: never changed
    dt = [make_plan(s, "v").impacts[0].params.timestep for s in (soft, stiff)]
    assert dt[1] < dt[0] / 3  # the Rayleigh time falls as E^(-1/2)
    with pytest.raises(SpecError) as err:
        parse_spec(spec_with(bed__material={**base, "youngs_modulus": 1e13}))
    assert err.value.key == "bed.material.youngs_modulus" and "1e+11" in str(err.value)


@pytest.mark.parametrize("fidelity,bed,expected", [
    ("tiny", {}, 5e7),  # tiny keeps the soft catalogue default (tests only)
    ("draft", {}, 2e8),  # draft and above: the modulus study's converged stiffness
    ("reference", {}, 2e8),
    ("draft", {"bed__youngs_modulus": 1e9}, 1e9),  # a stated modulus wins
    ("tiny", {"bed__youngs_modulus": 2e7}, 2e7),
])
def test_the_level_sets_the_grains_modulus_unless_the_spec_does(fidelity, bed, expected):
    spec = parse_spec(spec_with(fidelity=fidelity, **bed))
    assert _bed_modulus(spec) == expected


def _bed_modulus(spec) -> float:
    """The grains' modulus the spec's first bed simulates (contacts.simulated_material decided it)."""
    from campaign.plan import make_plan

    return make_plan(spec, "v").beds[0].params.contacts.youngs[0]


def test_bad_inline_material_order():
    with pytest.raises(SpecError) as err:
        parse_spec(spec_with(bed__material={"d_min": 3e-3, "d_max": 2e-3, "bulk_density": 1500.0}))
    assert err.value.key == "bed.material.d_min"


def test_toml_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\nname = "y"\n')
    with pytest.raises(SpecError, match="bad.toml.*not valid TOML"):
        load_spec(p)
    with pytest.raises(SpecError, match="file not found"):
        load_spec(tmp_path / "none.toml")


def test_seed_in_two_places_is_refused():
    with pytest.raises(SpecError, match="give the seed in one place"):
        parse_spec(spec_with(bed__seed=3, sweep__seed=[1, 2]))
    d = spec_with(sweep__seed=[1, -2])
    del d["bed"]["seed"]
    with pytest.raises(SpecError, match=r"sweep.seed\[1\] = -2: out of range"):
        parse_spec(d)
    d["sweep"]["seed"] = [4, 4]
    with pytest.raises(SpecError, match=r"sweep.seed = 4: duplicate"):
        parse_spec(d)


def test_scene_knobs_and_the_dem_modulus_reach_the_plan():
    from campaign.plan import make_plan

    plan = make_plan(parse_spec(spec_with(scene={"n_size_bins": 2, "mesh_level": 2, "settle_ke": 2e-5},
                                          bed__youngs_modulus=2e8)), "v")
    bed, imp = plan.beds[0].params, plan.impacts[0].params
    assert len(bed.grain_bins) == 2 and imp.mesh_level == 2 and bed.contacts.youngs[0] == 2e8
    assert bed.fidelity == "draft[mesh_level=2,n_size_bins=2,settle_ke=2e-05]"
