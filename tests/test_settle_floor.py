"""The settling floor: past a stated multiple of its minimum steps, a bed whose rolling model keeps its grains stirring
is settled below a stated multiple of its threshold; a bed settled by its threshold before then is the same bed."""

import dataclasses
import json
import math
import re
import threading

import pytest
from conftest import REPO, campaign_cli, needs_liggghts

from campaign.errors import SpecError
from campaign.kinds.bed import how_settled, render_bed
from campaign.machine import Machine
from campaign.model.spec import load_spec, parse_spec
from campaign.plan import make_plan
from campaign.read.cost import expected_steps
from campaign.rundir.identity import params_dict
from campaign.run.attempt import execute_run
from campaign.run.tasks import Task

SETTLED_RE = re.compile(r"^CAMPAIGN settled step (\d+) ke_mean (\S+)", re.MULTILINE)


def spec_with(scene):
    return parse_spec({"name": "f", "fidelity": "tiny",
                       "bed": {"material": "glass-beads", "container": "pvc-bucket", "seed": 7},
                       "sweep": {"impactor": ["steel-sphere-1.3"], "v_c": [2.0], "g_eff": [9.81]},
                       "scene": scene}, source="f.toml")


def test_a_bed_without_a_floor_keeps_its_identity_and_its_deck_has_no_floor():
    plain = make_plan(load_spec(REPO / "campaigns" / "tiny.toml"), "any").beds[0].params
    assert plain.settle_floor == 0 and plain.floor_after_steps == 0
    assert "settle_floor" not in params_dict(plain) and "floor_after_steps" not in params_dict(plain)
    assert "floor" not in render_bed(plain)["in.bed"]


def test_the_floor_comes_after_the_stated_multiple_of_the_minimum_steps_in_whole_checks():
    p = make_plan(spec_with({"settle_floor": 10.0, "settle_floor_after": 4.0}), "any").beds[0].params
    assert p.settle_floor == 10.0
    assert p.floor_after_steps % p.check_every == 0
    assert 4 * p.min_settle_steps <= p.floor_after_steps < 4 * p.min_settle_steps + p.check_every
    deck = render_bed(p)["in.bed"]
    assert f"${{step_now}} >= {p.floor_after_steps} && ${{ke_mean}} < " in deck
    assert "jump SELF settled_at_floor" in deck


@pytest.mark.parametrize("scene, key", [({"settle_floor": -1.0}, "settle_floor"),
                                        ({"settle_floor": 10.0, "settle_floor_after": 0.5}, "settle_floor_after")])
def test_a_bad_floor_is_refused_naming_the_key(scene, key):
    with pytest.raises(SpecError, match=key):
        spec_with(scene)


def test_a_bed_given_a_floor_is_priced_to_the_step_it_acts_from():
    plain = make_plan(spec_with({}), "any").beds[0].params
    floored = make_plan(spec_with({"settle_floor": 10.0, "settle_floor_after": 4.0}), "any").beds[0].params
    m = Machine()
    assert expected_steps(plain, m) == pytest.approx(plain.min_settle_steps * m.settle_steps_factor)
    assert expected_steps(floored, m) == floored.floor_after_steps > expected_steps(plain, m)


def test_plan_says_when_the_floor_acts(tmp_path):
    spec = tmp_path / "f.toml"
    spec.write_text('name = "f"\nfidelity = "tiny"\n[bed]\nmaterial = "glass-beads"\ncontainer = "pvc-bucket"\n'
                    '[sweep]\nimpactor = ["steel-sphere-1.3"]\nv_c = [2.0]\ng_eff = [9.81]\n'
                    '[scene]\nsettle_floor = 10\n')
    out = campaign_cli("plan", spec, "--runs", tmp_path / "runs", check=True).stdout
    assert re.search(r"still settling past step [\d,]+ .*settled once below 10x its threshold", out)


def test_how_a_bed_settled_is_read_from_its_screen(tmp_path):
    (tmp_path / "stdout.txt").write_text("CAMPAIGN settled at the floor step 4000 (10x the threshold, past step 3900)\n"
                                         "CAMPAIGN settled step 4000 ke_mean 1e-9\n")
    assert how_settled(tmp_path) == {"settled_step": 4000, "settled_at_floor": True}
    (tmp_path / "stdout.txt").write_text("CAMPAIGN settled step 5000 ke_mean 1e-9\n")
    assert how_settled(tmp_path) == {"settled_step": 5000, "settled_at_floor": False}


# ---------------------------------------------------------------- the real LIGGGHTS

def run_bed(tmp_path, name, **changes):
    m = Machine()
    base = make_plan(load_spec(REPO / "campaigns" / "tiny.toml"), m.version()).beds[0].params
    rd = tmp_path / name
    rd.mkdir()
    st = execute_run(Task(name, rd, dataclasses.replace(base, **changes), ()), m, 1, 0, 300, threading.Event(),
                     lambda s: None)
    assert st["state"] == "done", st
    return base, rd, st


@needs_liggghts
def test_a_floor_that_would_act_later_leaves_the_bed_as_it_was(tmp_path):
    base, plain, _ = run_bed(tmp_path, "plain")
    step = how_settled(plain)["settled_step"]
    later = math.ceil((step + 1) / base.check_every) * base.check_every + base.check_every
    _, floored, st = run_bed(tmp_path, "floored", settle_floor=1000.0, floor_after_steps=later)
    a, b = (SETTLED_RE.search((rd / "stdout.txt").read_text()).groups() for rd in (plain, floored))
    assert a == b  # the same settled step and energy, to every digit
    assert st["bed"]["settled_at_floor"] is False


@needs_liggghts
def test_a_bed_past_its_floor_step_settles_at_the_floor(tmp_path):
    base, plain, _ = run_bed(tmp_path, "plain")
    step = how_settled(plain)["settled_step"]
    after = base.min_settle_steps + base.check_every  # long before the threshold is reached
    assert after < step
    _, floored, st = run_bed(tmp_path, "floored", settle_floor=1000.0, floor_after_steps=after)
    got = how_settled(floored)
    assert got["settled_at_floor"] and after <= got["settled_step"] < step
    assert json.loads((floored / "bed.json").read_text())["settled_at_floor"] is True
    assert st["bed"]["settled_step"] == got["settled_step"]
