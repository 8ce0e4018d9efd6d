"""Result rows that outlive their run folders (bench/benchlib.py): a later session on a new machine keeps
what an earlier one measured, but only for cases planned with the same parameters."""

import math
import sys
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import benchlib  # noqa: E402

from campaign.model.spec import parse_spec  # noqa: E402

SPEC = {"name": "rows", "fidelity": "tiny", "bed": {"material": "glass-beads", "container": "pvc-bucket"},
        "sweep": {"impactor": ["steel-sphere-1.3"], "v_c": [1.0, 2.0], "seed": [1, 2]}}


def test_planned_case_keys_name_each_impact_by_its_parameters_whatever_the_version():
    keys = benchlib.planned_case_keys(parse_spec(SPEC))
    assert sorted(keys) == [(1.0, 1), (1.0, 2), (2.0, 1), (2.0, 2)] and len(set(keys.values())) == 4
    assert keys == benchlib.planned_case_keys(parse_spec(SPEC))  # stable
    other = benchlib.planned_case_keys(parse_spec({**SPEC, "scene": {"dt_fraction": 0.1}}))
    assert not set(other.values()) & set(keys.values())  # another step: other cases


def test_committed_rows_stand_only_for_planned_unchanged_cases_not_on_disk(tmp_path):
    planned = {("a", 1.0, 1): "k1", ("a", 2.0, 1): "k2", ("a", 3.0, 1): "k3", ("a", 4.0, 1): "k4"}
    coords = ["study", "v_c", "seed"]
    fresh = pd.DataFrame([{"study": "a", "v_c": 1.0, "seed": 1, "d": 0.5, "case_key": "k1", "commit": "new"}])
    pd.DataFrame([
        {"study": "a", "v_c": 1.0, "seed": 1, "d": 9.0, "case_key": "k1", "commit": "old"},  # on disk now: fresh wins
        {"study": "a", "v_c": 2.0, "seed": 1, "d": 2.0, "case_key": "k2", "commit": "old"},  # kept
        {"study": "a", "v_c": 3.0, "seed": 1, "d": 3.0, "case_key": "changed", "commit": "old"},  # case changed: out
        {"study": "b", "v_c": 1.0, "seed": 1, "d": 4.0, "case_key": "k9", "commit": "old"},  # not planned: out
        {"study": "a", "v_c": 4.0, "seed": 1, "d": 5.0, "case_key": None, "commit": "old"},  # legacy row, no key
    ]).to_csv(tmp_path / "rows.csv", index=False)
    got = benchlib.keep_committed(fresh, tmp_path / "rows.csv", planned, coords)
    assert got.set_index("v_c")["d"].to_dict() == {1.0: 0.5, 2.0: 2.0}
    assert got.set_index("v_c")["commit"].to_dict() == {1.0: "new", 2.0: "old"}  # each row keeps its provenance
    with_legacy = benchlib.keep_committed(fresh, tmp_path / "rows.csv", planned, coords, legacy=True)
    assert with_legacy.set_index("v_c")["d"].to_dict() == {1.0: 0.5, 2.0: 2.0, 4.0: 5.0}
    assert with_legacy.set_index("v_c").loc[4.0, "case_key"] == "k4"  # blessed with the key planned now
    assert benchlib.keep_committed(fresh, tmp_path / "none.csv", planned, coords).equals(fresh)
    assert "1 at `new` (" in benchlib.rows_made_by(got.assign(date="2026-12-17"))


def test_a_study_point_whose_committed_rows_stand_is_not_run_again(tmp_path, monkeypatch):
    import convergence

    ax = convergence.AXES["timestep"]
    data = {**SPEC, "name": "convergence"}
    spec = parse_spec(data)
    monkeypatch.setattr(benchlib, "RESULTS", tmp_path)
    runs = tmp_path / "runs"  # nothing on disk
    assert convergence.missing_seeds(ax, "sphere", 0.25, spec, runs) == [1, 2]
    keys = benchlib.planned_case_keys(spec)
    rows = [{"study": "timestep", "subject": "sphere", "value": "0.25", "seed": s, "v_c": v, "d": 0.01, "case_key": k}
            for (v, s), k in keys.items() if s == 1]
    rows.append({"study": "timestep", "subject": "sphere", "value": "0.25", "seed": 2, "v_c": 1.0, "d": 0.01,
                 "case_key": "another-case"})  # seed 2 at 1 m/s was planned otherwise then: it does not stand
    pd.DataFrame(rows).to_csv(tmp_path / "convergence.csv", index=False)
    assert convergence.missing_seeds(ax, "sphere", 0.25, spec, runs) == [2]


def test_the_cluster_specs_of_the_study_plan_the_study_s_own_runs():
    import re

    import convergence

    from campaign.model.spec import load_spec

    specs = sorted((benchlib.ROOT / "bench" / "specs").glob("convergence-*.toml"))
    assert specs
    subjects = set()
    for path in specs:
        axis, value, subject = re.match(r"convergence-([a-z-]+?)-([0-9pe]+)(?:-([a-z]+))?\.toml", path.name).groups()
        value, subject = float(value.replace("p", ".")), subject or "sphere"
        subjects.add(subject)
        assert convergence.cluster_spec_path(axis, value, subject) == path  # the name the study looks for
        point = parse_spec(convergence.point_spec(subject, convergence.AXES[axis], value, 4.5))
        assert benchlib.planned_case_keys(load_spec(path)) == benchlib.planned_case_keys(point), path.name
    assert subjects == set(convergence.SUBJECTS)
    assert convergence.cluster_spec_path("modulus", 5e9, "disk").name == "convergence-modulus-5e9-disk.toml"
    import tomllib

    from campaign.model.spec import spec_toml

    data = {"name": "x", "ok": True, "bed": {"a": 1e12, "b": "q\"s", "material": {"id": "m", "friction": 0.1}},
            "sweep": {"v": [1.0, 2]}, "run": {"output": {"every": 3}}}
    assert tomllib.loads(spec_toml(data, "h\n\nmore")) == data


def test_a_point_short_of_its_seeds_is_listed_as_not_measured_and_priced_for_the_seeds_it_lacks():
    import convergence

    ax = convergence.AXES["settle"]  # three seeds
    summ = pd.DataFrame([{"study": "settle", "subject": "sphere", "value": "1e-05", "v_c": v, "n": n}
                         for v, n in ((1.0, 2), (3.0, 2), (5.0, 3))]
                        + [{"study": "settle", "subject": "sphere", "value": "1e-06", "v_c": v, "n": 3}
                           for v in (1.0, 3.0, 5.0)])
    text = "\n".join(convergence.missing_md(summ, 4.5))
    assert "| sphere | settle | 1e-05 | 3 (2 measured) |" in text  # the fewest seeds over its speeds
    assert "| sphere | settle | 1e-06 |" not in text  # every seed measured
    unmeasured = "\n".join(convergence.missing_md(summ[summ.value != "1e-05"], 4.5))

    def cost(md):
        return float(next(r for r in md.splitlines() if r.startswith("| sphere | settle | 1e-05 |")).split("|")[-3])

    assert "| sphere | settle | 1e-05 | 3 |" in unmeasured
    assert len(ax.seeds) == 3 and abs(cost(text) - cost(unmeasured) / 3) <= 0.05 + 1e-9  # the one seed it lacks
    beyond = "\n".join(convergence.missing_md(summ.iloc[0:0], 4.5))  # a cluster point names its committed spec
    assert "| sphere | grains | 9.0 | 2 | 435,481 |" in beyond and "`bench/specs/convergence-grains-9.toml` |" in beyond


def test_the_ladder_states_its_cheapest_level_within_5_percent_or_the_closest_with_its_speed_up():
    import json

    import ladder

    rows = pd.read_csv(ladder.RUN_ROWS)  # the committed runs' rows (real LIGGGHTS results)
    naive = json.loads((benchlib.RESULTS / "naive.json").read_text())
    agg = ladder.errors(rows)
    text = ladder.report(agg, naive, pd.DataFrame(), None, rows)
    statements = [line for line in text.splitlines() if "within 5 % of the reference in d and t_c" in line]
    assert len(statements) == 2  # median and max over the cases
    for line in statements:  # whichever it is, the level is named with its cost, speed-up and cases
        assert "**" in line and "core-s per case" in line and "faster than the naive deck" in line, line
        assert "its errors over" in line and "m/s)" in line, line
    # a level within 5 % in both: named as the cheapest
    good = agg.copy()
    good.loc[good.level == "standard", ["err_d", "err_t_c"]] = 0.01
    text = ladder.report(good, naive, pd.DataFrame(), None, rows)
    assert "Cheapest level within 5 % of the reference in d and t_c (median over the cases): **standard**" in text


def test_the_ladder_costs_a_case_by_the_runs_on_this_disk_where_it_has_any():
    import ladder

    q = {"d": 0.02, "t_c": 0.05, "a_peak": 50.0, "a_stop": 10.0, "n_grains": 1000, "flags": ""}
    rows = pd.DataFrame([  # a kept row (no run folder: another host) and one measured here, for the same case
        {"level": "reference", "v_c": 1.0, "seed": 1, "run": None, "core_s": 2600.0, **q},
        {"level": "reference", "v_c": 1.0, "seed": 2, "run": "impact-aaaa", "core_s": 5000.0, **q},
        {"level": "reference", "v_c": 2.0, "seed": 1, "run": None, "core_s": 3000.0, **q},  # none here: the record's
        {"level": "draft", "v_c": 1.0, "seed": 1, "run": "impact-bbbb", "core_s": 400.0, **q}])
    agg = ladder.errors(rows).set_index(["level", "v_c"])
    assert agg.loc[("reference", 1.0), "core_s"] == 5000.0 and agg.loc[("reference", 2.0), "core_s"] == 3000.0
    assert agg.loc[("reference", 1.0), "n"] == 2  # the errors still use both seeds
    assert agg.loc[("draft", 1.0), "core_s"] == 400.0


def test_the_convergence_report_names_each_quantity_s_converged_value_or_its_trend_on_every_axis():
    import convergence

    df = pd.read_csv(benchlib.RESULTS / "convergence.csv", dtype={"value": str})  # the committed rows (real runs)
    b = convergence.budget(convergence.summarise(df))
    text = "\n".join(convergence.converged_md(b))
    for subject, sb, studies in convergence._by_subject(b):
        assert f"**{subject}**" in text
        rows = [r for r in text.split(f"**{subject}**")[1].split("**")[0].splitlines() if r.startswith("| ")][1:]
        assert len(rows) == len(set(sb.v_c)) * len(convergence.QUANTITIES)  # every speed and quantity
        for r in rows:  # every axis with two points says a value and how it was had
            cells = r.strip("|").split("|")[2:]
            assert len(cells) == len(studies)
            assert all(c.strip() == "-" or c.strip().endswith(("(c)", "(x)", "a step)")) for c in cells), r
    assert "(c)" in text and "a step)" in text


def test_a_point_whose_replicate_beds_cost_very_differently_is_said_to_be_measured_under_load():
    import convergence

    quantities = {q: [1.0, 1.1, 1.2, 1.3] for q in convergence.QUANTITIES}
    rows = pd.DataFrame({"study": "timestep", "subject": "disk", "value": "0.1", "x": 0.1, "flags": "",
                         "seed": [1, 2, 1, 2], "v_c": [0.3, 0.3, 2.5, 2.5], "core_s": [100.0, 110.0, 120.0, 130.0],
                         "n_grains": 21727, "bed_core_s": [384.0, 410.0, 384.0, 410.0], **quantities})
    assert convergence.cost_cell(convergence.summarise(rows)) == "115 core-s, 21727 grains"  # 1.07x: the seeds' own
    loaded = convergence.summarise(rows.assign(bed_core_s=[384.0, 1876.0, 384.0, 1876.0]))
    assert convergence.cost_cell(loaded).startswith(
        "115 core-s, 21727 grains (its beds took 384 to 1876 core-s, 4.9x: measured under load")


def test_the_grain_size_extrapolation_reads_the_power_law_at_the_real_beads_with_its_spread():
    import convergence

    ax = convergence.AXES["grains-standard"]
    xs = [4.5, 6.0, 9.0, 12.0]
    ys = [5.0 - 3.0 * (1 / x) ** 1.0 for x in xs]
    e = convergence.extrapolate_to(ax, xs, ys, [0.0] * 4, 57.0, draws=20)
    assert abs(e["p"] - 1.0) < 0.05 and abs(e["q_inf"] - 5.0) < 0.01
    assert abs(e["q_at"] - (5.0 - 3.0 / 57.0)) < 0.01 and e["bounded_share"] == 0.0
    noisy = convergence.extrapolate_to(ax, xs, ys, [0.05] * 4, 57.0, draws=200)
    assert noisy["q_at_lo"] < noisy["q_at"] < noisy["q_at_hi"]
    assert convergence.extrapolate_to(ax, xs[:2], ys[:2], [0.0] * 2, 57.0) is None  # two points fit any law


def test_the_committed_rows_are_keyed_as_their_cases_are_planned_now():
    # a committed row stands for its case only while its key is the case's as planned (keep_committed): a change of
    # the parameters' JSON form that moves every key would silently drop every committed row of a report
    import convergence
    import ladder

    planned = {}
    for ax, subject, value, data in convergence.points(list(convergence.ORDER), list(convergence.SUBJECTS), 4.5):
        keys = benchlib.planned_case_keys(parse_spec(data, source="x"))
        planned.update({(ax.name, subject, str(value), s, v): k for (v, s), k in keys.items()})
    rows = pd.read_csv(benchlib.RESULTS / "convergence.csv", dtype={"value": str})
    stale = [tuple(r[c] for c in convergence.COORDS) for _, r in rows.iterrows()
             if planned.get((r["study"], r["subject"], r["value"], int(r["seed"]), round(float(r["v_c"]), 6))) != r["case_key"]]
    assert not stale, f"{len(stale)} of {len(rows)} rows of convergence.csv keyed otherwise than planned: {stale[:3]}"
    planned = {}
    for level in ladder.LEVELS + ("reference",):
        keys = benchlib.planned_case_keys(parse_spec(ladder.level_spec(level), source="x"))
        planned.update({(level, v, s): k for (v, s), k in keys.items()})
    rows = pd.read_csv(ladder.RUN_ROWS)
    stale = [r["level"] for _, r in rows.iterrows()
             if planned.get((r["level"], round(float(r["v_c"]), 6), int(r["seed"]))) != r["case_key"]]
    assert not stale, f"{len(stale)} of {len(rows)} rows of ladder_runs.csv keyed otherwise than planned"


def test_the_committed_refinement_rows_are_keyed_as_their_cases_are_planned_now():
    import refinement

    planned = dict(refinement.bulk_keys())
    for study in refinement.STUDIES.values():
        for variant in study.variants:
            spec = parse_spec(refinement.variant_spec(study, variant), source="x")
            planned.update({(study.name, variant, v, s): k for (v, s), k in benchlib.planned_case_keys(spec).items()})
    rows = pd.read_csv(benchlib.RESULTS / "refinement.csv")
    coord = [(r["study"], r["test"], str(r["d_mean"]), int(r["seed"])) if r["study"] == "bulk" else
             (r["study"], r["variant"], round(float(r["v_c"]), 6), int(r["seed"])) for _, r in rows.iterrows()]
    stale = [c for c, (_, r) in zip(coord, rows.iterrows()) if planned.get(c) != r["case_key"]]
    assert not stale, f"{len(stale)} of {len(rows)} rows of refinement.csv keyed otherwise than planned: {stale[:3]}"


def _cost_rows(**over):
    # seed 1: two impacts on one bed, both priced; seed 2: one of its two impacts done
    base = {"study": "s", "variant": "v", "core_s": 10.0, "noise": 0.2, "bed_core_s": 100.0, "bed_grains": 1000,
            "bed_layering": 0.9, "bed_misplaced": float("nan")}
    rows = [{**base, "seed": 1, "v_c": 1.0, "bed": "b1"}, {**base, "seed": 1, "v_c": 2.0, "bed": "b1", "noise": 0.4},
            {**base, "seed": 2, "v_c": 1.0, "bed": "b2", "bed_layering": 0.8}]
    return pd.DataFrame([{**r, **over} for r in rows])


PLANNED = {("s", "v", v, seed): f"k{v}{seed}" for v in (1.0, 2.0) for seed in (1, 2)}


def test_a_variant_is_priced_by_its_seeds_whose_every_impact_is_done_each_bed_once():
    import refinement

    c = refinement.variant_cost(_cost_rows(), PLANNED, "s", "v")
    assert c["seeds_costed"] == 1 and c["core_s_per_seed"] == 120.0  # seed 1: its bed once and two impacts
    assert c["grains_per_seed"] == 1000 and abs(c["layering"] - 0.85) < 1e-12 and c["noise"] == 0.2
    # a row kept from before rows carried their cost prices nothing: a partial sum is no cost
    c = refinement.variant_cost(_cost_rows(core_s=float("nan")), PLANNED, "s", "v")
    assert c["seeds_costed"] == 0 and c["core_s_per_seed"] != c["core_s_per_seed"]


def test_a_variant_none_of_whose_seeds_is_priced_keeps_its_committed_cost_with_its_commit(tmp_path, monkeypatch):
    import refinement

    monkeypatch.setattr(benchlib, "RESULTS", tmp_path)
    monkeypatch.setattr(refinement, "STUDIES", {"s": refinement.Study("s", "x", (1, 2), {"v": {}, "w": {}, "x": {}},
                                                                       "v", "")})
    pd.DataFrame([{"study": "s", "variant": x, "core_s_per_seed": 99.0, "grains_per_seed": 5.0, "seeds_costed": 3,
                   "layering": 0.7, "misplaced": 0.01, "noise": 0.3, "commit": "old", "host": "h", "date": "d"}
                  for x in ("v", "w", "x")]).to_csv(tmp_path / refinement.COSTS_CSV, index=False)
    unpriced = _cost_rows(core_s=float("nan"), noise=float("nan"), bed=None)
    priced = _cost_rows(variant="w", commit="new", host="h2", date="d2")
    costs = refinement.costs_of(pd.concat([unpriced, priced]),
                                {**PLANNED, **{("s", "w", v, s): k for (_, _, v, s), k in PLANNED.items()}}).set_index("variant")
    assert costs.loc["v", "core_s_per_seed"] == 99.0 and costs.loc["v", "commit"] == "old"
    assert costs.loc["v", "noise"] == 0.3  # measured on impacts no longer on disk
    # priced afresh from its rows, at the commit its rows were collected at (not the report's)
    assert costs.loc["w", "core_s_per_seed"] == 120.0 and costs.loc["w", "commit"] == "new"
    assert costs.loc["w", "date"] == "d2"
    # no rows of cases planned as now (its cases changed): its old price is another case's, kept nowhere
    assert costs.loc["x", "seeds_costed"] == 0 and costs.loc["x", "commit"] == ""
    assert costs.loc["x", "core_s_per_seed"] != costs.loc["x", "core_s_per_seed"]


def test_a_refinement_seed_whose_committed_rows_stand_is_not_run_again(tmp_path, monkeypatch):
    import refinement

    study = refinement.STUDIES["refine-standard"]
    monkeypatch.setattr(benchlib, "RESULTS", tmp_path)
    runs = tmp_path / "runs"  # nothing on disk
    assert refinement.seeds_to_run(study, "quarter", runs) == [2, 3, 4]
    keys = benchlib.planned_case_keys(parse_spec(refinement.variant_spec(study, "quarter"), source="x"))
    rows = [{"study": study.name, "variant": "quarter", "v_c": v, "seed": s, "d": 0.01, "case_key": k}
            for (v, s), k in keys.items() if s in (2, 3)]
    rows[-1]["case_key"] = "another-case"  # planned otherwise then: seed 3 has a case to run
    pd.DataFrame(rows).to_csv(tmp_path / "refinement.csv", index=False)
    assert refinement.seeds_to_run(study, "quarter", runs) == [3, 4]
    assert refinement.seeds_to_run(study, "quarter-refined", runs) == [2, 3, 4]  # another variant's rows stand not


def test_refinement_seeds_are_checked_against_the_studies_before_anything_runs(tmp_path, capsys):
    import refinement

    runs = tmp_path / "runs"
    for bad in ("1", "2,x"):
        with pytest.raises(SystemExit) as exc:
            refinement.main(["--run", "--study", "reduced-rd6", "--seeds", bad, "--runs", str(runs)])
        assert exc.value.code == 2
        assert f"--seeds {bad}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        refinement.main(["--run", "--seeds", "5", "--runs", str(runs)])
    assert "seeds: 2, 3, 4" in capsys.readouterr().err  # the allowed ones named
    assert not runs.exists()  # nothing ran


def test_the_refinement_cluster_specs_plan_the_study_s_own_runs():
    import refinement

    from campaign.model.spec import load_spec

    specs = sorted((benchlib.ROOT / "bench" / "specs").glob("refinement-*.toml"))
    assert specs
    for path in specs:
        (study, variant), = [(s, v) for s, st in refinement.STUDIES.items() for v in st.variants
                             if refinement.cluster_spec_path(s, v) == path]
        data = refinement.variant_spec(refinement.STUDIES[study], variant)
        assert benchlib.planned_case_keys(load_spec(path)) == benchlib.planned_case_keys(parse_spec(data)), path.name


def _grain_summ(points, law, se=0.0, cost=(0.1, 0.3, 1.0, 3.0)):
    rows = []
    for (x, c) in zip(points, cost):
        for v_c in (1.0, 3.0, 5.0):
            rows.append({"study": "grains-standard", "subject": "sphere", "value": str(x), "v_c": v_c, "x": x, "n": 3,
                         "core_s": 3600 * c, "n_grains": int(1000 * x ** 3),
                         **{f"{q}_mean": law(q, x, v_c) for q in ("d", "t_c")},
                         **{f"{q}_se": se for q in ("d", "t_c")}})
    return pd.DataFrame(rows)


def test_the_level_converged_in_grain_size_is_the_cheapest_point_within_5_percent_of_the_extrapolated_truth():
    import convergence

    # d grows toward its truth as the grains shrink (d = v (1 - 0.6 d/R)); t_c is flat
    def law(q, x, v_c):
        return v_c * (1 - 0.6 / x) if q == "d" else 0.05

    summ = _grain_summ([4.5, 6.0, 9.0, 12.0], law)
    g = convergence.grain_level(summ, draws=20)
    truth = 1 - 0.6 / convergence.REAL_R_OVER_D
    expect = {x: (1 - 0.6 / x) / truth - 1 for x in (4.5, 6.0, 9.0, 12.0)}  # -12.4, -9.1, -5.7, -4.0 %
    assert [round(e, 3) for e in g["worst_error"]] == [round(expect[x], 3) for x in (4.5, 6.0, 9.0, 12.0)]
    assert list(g["converged"]) == [False, False, False, True] and set(g["worst_at"]) <= {
        f"d at {v:g} m/s" for v in (1, 3, 5)}
    text = "\n".join(convergence.grain_level_md(g, summ))
    assert "Converged in grain size: R/d 12" in text
    # a point short of its seeds has no scatter yet: it is shown against the complete points' truth, never named
    short = summ.assign(n=[1 if x == 12.0 else 3 for x in summ.x], d_sd=0.01, t_c_sd=0.001)
    gs = convergence.grain_level(short, draws=20)
    assert list(gs["x"]) == [4.5, 6.0, 9.0, 12.0] and list(gs["provisional"]) == [False, False, False, True]
    assert round(gs["worst_error"].iloc[-1], 3) == round(expect[12.0], 3) and not gs["converged"].any()
    assert gs["error_bound"].iloc[-1] > abs(expect[12.0])  # its borrowed scatter widens its bound
    best, ok = convergence.pick_grain_level(gs)
    assert best["x"] == 9.0 and not ok  # within 5 % at R/d 12, but one seed names nothing
    text = "\n".join(convergence.grain_level_md(gs, short))
    assert "| 1 of 3 | provisional (at 1 / 3 / 5 m/s" in text and "the closest, R/d 9," in text
    # where the fitted law comes within 5 % of its value at the beads: (1 - 0.6 / x) / truth >= 0.95 from R/d 10 on
    text = "\n".join(convergence.grain_level_md(gs, short, convergence.grain_truths(short, draws=20)))
    assert "within 5 % of their values at the paper's beads from R/d 10 on (d at" in text
    assert convergence.needed_x({(3.0, "t_c"): {"how": "flat", "q_at": 0.05}}) is None  # a flat quantity needs nothing
    # short of a speed too: judged over the speeds it has
    part = short[~((short.x == 12.0) & (short.v_c == 5.0))]
    assert convergence.grain_level(part, draws=20).set_index("x").loc[12.0, "speeds"] == "1 / 3"
    # two points are no truth: nothing is called converged
    few = summ[summ.x <= 6.0]
    assert convergence.grain_level(few, draws=20).empty
    assert "Not yet" in "\n".join(convergence.grain_level_md(convergence.grain_level(few, draws=20), few))
    few = short[short.x >= 9.0]
    assert "9, 12 (n=1 of 3)" in "\n".join(convergence.grain_level_md(convergence.grain_level(few, draws=20), few))


def test_a_quantity_flat_along_the_grain_axis_has_its_finest_point_for_truth_not_a_power_law_through_noise():
    import convergence

    # t_c wanders within its scatter (no power law through it: p at a bound); d follows its law
    wander = {4.5: 0.0630, 6.0: 0.0616, 9.0: 0.0625, 12.0: 0.0620}

    def law(q, x, v_c):
        return v_c * (1 - 0.6 / x) if q == "d" else wander[x]

    summ = _grain_summ([4.5, 6.0, 9.0, 12.0], law, se=0.0015)
    ax = convergence.AXES[convergence.GRAIN_AXIS]
    s = summ[summ.v_c == 3.0]
    assert convergence.extrapolate_to(ax, s.x.tolist(), s.t_c_mean.tolist(), s.t_c_se.tolist(), 57.0, draws=20) is None
    flat = convergence.grain_truth(ax, s, "t_c", draws=20)
    assert flat["how"] == "flat" and flat["q_at"] == 0.0620 and (flat["q_at_lo"], flat["q_at_hi"]) == (0.0605, 0.0635)
    assert convergence.grain_truth(ax, s, "d", draws=20)["how"] == "extrapolated"
    g = convergence.grain_level(summ, draws=20)
    assert list(g["x"]) == [4.5, 6.0, 9.0, 12.0]  # a truth at every speed: the points are judged
    t_c_err = {x: wander[x] / 0.0620 - 1 for x in wander}
    assert all(abs(r.worst_error) >= abs(t_c_err[r.x]) - 1e-12 for r in g.itertuples())
    # a quantity neither flat nor a power law leaves no truth
    jumpy = _grain_summ([4.5, 6.0, 9.0], lambda q, x, v_c: {4.5: 1.0, 6.0: 2.0, 9.0: 1.0}[x], se=0.01)
    assert convergence.grain_level(jumpy, draws=20).empty


def _settle_rows(d_change, t_c_change, speeds=(1.0, 3.0, 5.0), se=0.0):
    """The settle axis' sphere points at 1e-6 and 1e-5 m g d: the second moves d and t_c by the given factors."""
    rows = []
    for x, f_d, f_t in ((1e-6, 1.0, 1.0), (1e-5, 1 + d_change, 1 + t_c_change)):
        for v_c in speeds:
            rows.append({"study": "settle", "subject": "sphere", "value": str(x), "v_c": v_c, "x": x, "n": 3,
                         "core_s": 1.0, "n_grains": 100, "d_mean": 0.04 * f_d, "t_c_mean": 0.06 * f_t,
                         "d_se": se, "t_c_se": se, "n_floor": 0})
    return pd.DataFrame(rows)


def test_a_point_whose_beds_settled_at_the_floor_is_drawn_within_the_settle_axis_bound_on_ten_times_the_energy():
    import convergence

    def law(q, x, v_c):
        return v_c * (1 - 0.6 / x) if q == "d" else 0.05

    grains = _grain_summ([4.5, 6.0, 9.0, 12.0], law, se=0.001).assign(n_floor=0)
    grains.loc[grains.x == 12.0, "n_floor"] = 3
    ungraded = {(v, q): 0.0 for v in (1.0, 3.0, 5.0) for q in ("d", "t_c", "a_peak", "a_stop")}
    summ = convergence.with_floor_bound(pd.concat([grains, _settle_rows(0.015, -0.057)], ignore_index=True),
                                        grading=ungraded)
    assert convergence.floor_bias(summ) == pytest.approx({(v, q): b for v in (1.0, 3.0, 5.0)
                                                         for q, b in (("d", 0.015), ("t_c", 0.057))})
    at = summ[(summ.study == "grains-standard") & (summ.x == 12.0)]
    assert at.d_floor.tolist() == pytest.approx((0.015 * at.d_mean).tolist())
    assert at.t_c_se_all.tolist() == pytest.approx([(0.001 ** 2 + (0.057 * 0.05) ** 2) ** 0.5] * 3)
    rest = summ[(summ.study == "grains-standard") & (summ.x < 12.0)]
    assert (rest.d_floor == 0).all() and rest.d_se_all.tolist() == pytest.approx(rest.d_se.tolist())
    # the point's own error is known only within the floor's bound: t_c (flat, truth at R/d 12) is off by up to it
    g = convergence.grain_level(summ, draws=20)
    assert g.set_index("x").loc[12.0, "error_bound"] >= 0.057
    assert "Beds settled at the floor" in "\n".join(convergence.real_beads_md(summ))
    # a change within the settle axis' scatter bounds by the scatter, not by the (smaller) change
    noisy = convergence.with_floor_bound(pd.concat([grains, _settle_rows(0.0, 0.0, se=0.0012)], ignore_index=True),
                                         grading=ungraded)
    assert convergence.floor_bias(noisy)[(3.0, "d")] == pytest.approx(0.0012 * 2 ** 0.5 / 0.04)
    # a floor point at a speed the settle axis did not measure: its bound is unknown, and said
    with pytest.raises(ValueError, match="v_c"):
        convergence.with_floor_bound(pd.concat([grains, _settle_rows(0.015, 0.05, speeds=(1.0, 3.0))]),
                                     grading=ungraded)


def test_a_point_whose_bed_grades_further_is_drawn_within_what_the_grading_did_at_r_d_6(tmp_path, monkeypatch):
    import dataclasses

    import convergence

    def law(q, x, v_c):
        return v_c * (1 - 0.6 / x) if q == "d" else 0.05

    assert not convergence._graded("grains-standard", 12.0)  # no point grades further now
    ax = convergence.AXES["grains-standard"]
    monkeypatch.setitem(convergence.AXES, "grains-standard",
                        dataclasses.replace(ax, point_scene=((12.0, (("refine_steps", 2),)),)))
    assert convergence._graded("grains-standard", 12.0) and not convergence._graded("grains-standard", 9.0)
    # refinement_diffs.csv: the graded bed against the one-step refinement where measured, else against the quarter
    diffs = tmp_path / "diffs.csv"
    pd.DataFrame([{"study": "reduced-rd6", "variant": "quarter-refined-narrow-2-in-place", "reference": ref,
                   "v_c": v, "quantity": q, "diff": diff, "se": 0.01}
                  for ref, v, diff in (("quarter-refined-narrow", 3.0, -0.03), ("quarter", 3.0, 0.08),
                                       ("quarter", 5.0, 0.005), ("quarter-refined-narrow", 1.0, 0.0))
                  for q in ("d", "t_c")]).to_csv(diffs, index=False)
    bias = convergence.grading_bias(diffs)
    assert bias == pytest.approx({(3.0, "d"): 0.03, (3.0, "t_c"): 0.03, (5.0, "d"): 0.01, (5.0, "t_c"): 0.01})
    grains = _grain_summ([4.5, 6.0, 9.0, 12.0], law, se=0.001).assign(n_floor=0)
    summ = convergence.with_floor_bound(grains, grading=bias)
    at = summ[summ.x == 12.0].set_index("v_c")
    assert at.loc[3.0, "d_grading"] == pytest.approx(0.03 * at.loc[3.0, "d_mean"])
    assert at.loc[3.0, "d_se_all"] == pytest.approx(math.hypot(0.001, 0.03 * at.loc[3.0, "d_mean"]))
    # at 1 m/s the same bed ran twice (no room for the extra zone: a difference of exactly zero): not measured there,
    # so the point's bound is unknown
    assert math.isnan(at.loc[1.0, "d_se_all"])
    assert (summ[summ.x < 12.0].d_grading == 0).all()


def test_the_finest_grain_point_is_held_out_against_what_the_coarser_points_predicted_for_it():
    import convergence

    def law(q, x, v_c):
        return v_c * (1 - 0.6 / x) if q == "d" else 0.05

    # three points: the next value of the axis (R/d 12) is predicted, before it runs
    three = _grain_summ([4.5, 6.0, 9.0], law, se=0.0005)
    h = convergence.held_out(three, draws=50)
    assert set(h.x) == {12.0} and "measured" not in h
    d3 = h[(h.v_c == 3.0) & (h.quantity == "d")].iloc[0]
    assert d3.predicted == pytest.approx(3 * (1 - 0.6 / 12), rel=1e-3) and d3.how == "extrapolated"
    assert h[(h.quantity == "t_c")].how.eq("flat").all()
    assert "not yet" in "\n".join(convergence.held_out_md(h))
    # four points on the same law: the finest agrees with what the other three predicted, and the axis' late point
    # (R/d 18, a cluster's) is predicted through all four before it runs
    four = _grain_summ([4.5, 6.0, 9.0, 12.0], law, se=0.0005)
    h = convergence.held_out(four, draws=50)
    held, ahead = h[h.x == 12.0], h[h.x == 18.0]
    assert set(h.x) == {12.0, 18.0} and (held.points == 3).all() and (held.z.abs() <= convergence.HELD_OUT_SIGMA).all()
    assert len(ahead) == 6 and (ahead.points == 4).all() and ahead.measured.isna().all()
    assert ahead[(ahead.v_c == 3.0) & (ahead.quantity == "d")].iloc[0].predicted == pytest.approx(3 * (1 - 0.6 / 18),
                                                                                                  rel=1e-3)
    # a finest point 10 % deeper than the law: d is said not to agree, t_c (flat) still does
    off = four.copy()
    off.loc[off.x == 12.0, "d_mean"] *= 1.1
    text = "\n".join(convergence.held_out_md(convergence.held_out(off, draws=50)))
    at12 = [r for r in text.splitlines() if r.startswith("| ") and r.split("|")[4].strip() == "12"]
    rows = [r for r in at12 if "| d |" in r]
    assert len(rows) == 3 and all("| no (" in r for r in rows)
    assert all("| yes (" in r for r in at12 if "| t_c |" in r)
    assert convergence.held_out(_grain_summ([4.5, 6.0], law, se=0.0005), draws=50).empty  # two points predict nothing
    # the next point with one seed of three: what it measured so far, its scatter the finest complete point's
    partial = four.assign(n=[1 if x == 12.0 else 3 for x in four.x], d_sd=0.002, t_c_sd=0.002)
    h = convergence.held_out(partial, draws=50)
    d3 = h[(h.v_c == 3.0) & (h.quantity == "d")].iloc[0]
    assert d3.points == 3 and d3.seeds == 1 and d3.measured_se == pytest.approx(0.002)
    assert abs(d3.z) <= convergence.HELD_OUT_SIGMA
    text = "\n".join(convergence.held_out_md(h))
    assert "(1 of 3 seeds)" in text and ", provisional |" in text
    # graded beyond the axis' refinement with its bound not yet measured: compared without it, and said
    h = convergence.held_out(partial.assign(d_grading=[math.nan if x == 12.0 else 0.0 for x in partial.x]), draws=50)
    assert h[(h.v_c == 3.0) & (h.quantity == "d")].iloc[0].measured_se == pytest.approx(0.002)
    assert "grading's bound not yet measured" in "\n".join(convergence.held_out_md(h))


def test_the_ladder_names_the_level_converged_in_grain_size_with_its_speed_up_or_says_why_not(tmp_path):
    import ladder

    path = tmp_path / "g.csv"
    naive = {"particle_steps_per_core_s": 2e6}
    assert "not yet named" in ladder.grain_level_line(path, naive)
    pd.DataFrame([{"x": 9.0, "worst_error": -0.057, "worst_at": "d at 1 m/s", "core_h_per_case": 0.4, "converged": False},
                  {"x": 12.0, "worst_error": -0.04, "worst_at": "d at 5 m/s", "core_h_per_case": 1.0, "converged": True}]
                 ).to_csv(path, index=False)
    line = ladder.grain_level_line(path, naive)
    # the speed-up is over the naive deck of the level's own grains: the whole bucket homogeneous at R/d 12
    same, ref = ladder.naive_estimate("any", 2e6, 12.0), ladder.naive_estimate("any", 2e6)
    assert 0.8 < same["grains"] / ref["grains"] / (12 / 4.5) ** 3 < 1.25  # grains ~ (R/d)^3
    assert same["timestep"] < ref["timestep"]  # finer grains, a shorter step: more steps
    assert f"{same['core_s_per_case_extrapolated'] / 3600:.0f}x faster than the naive deck of the same grains" in line
    assert "R/d 12" in line and f"({same['grains']:,} in the whole bucket" in line and "-4.0 %" in line
    assert "Fig. 2 and the held-out spheres at it" in line
    pd.DataFrame([{"x": 9.0, "worst_error": -0.057, "worst_at": "d at 1 m/s", "core_h_per_case": 0.4,
                   "converged": False}]).to_csv(path, index=False)
    assert "no point" in ladder.grain_level_line(path, None) and "-5.7 %" in ladder.grain_level_line(path, None)
    assert "0.40 core-hours per case" in ladder.grain_level_line(path, None)
    assert "faster than the naive deck of the same grains" in ladder.grain_level_line(path, naive)  # the closest's too
    # a finer point short of its seeds is said, and not named, however close
    pd.DataFrame([{"x": 9.0, "worst_error": -0.057, "worst_at": "d at 1 m/s", "core_h_per_case": 0.4, "seeds": 3,
                   "converged": False, "provisional": False},
                  {"x": 12.0, "worst_error": -0.03, "worst_at": "d at 3 m/s", "core_h_per_case": 1.3, "seeds": 1,
                   "converged": False, "provisional": True}]).to_csv(path, index=False)
    line = ladder.grain_level_line(path, None)
    assert "the closest, R/d 9," in line and "R/d 12, short of its seeds (1 so far), is -3.0 % off" in line


def test_the_reductions_error_enters_the_grain_axis_budget_combined_as_independent(tmp_path):
    import convergence

    rows = [{"study": s, "variant": v, "reference": r, "v_c": 3.0, "quantity": "d", "diff": x, "se": 0.01,
             "within": abs(x) <= 0.02} for (_, s, v, r), x in zip(convergence.REDUCTIONS[:2], (0.04, -0.03))]
    pd.DataFrame(rows).to_csv(tmp_path / "diffs.csv", index=False)
    text = "\n".join(convergence.reductions_md(tmp_path / "diffs.csv"))
    assert "+4.0 +/- 1.0 % *" in text and "-3.0 +/- 1.0 % *" in text
    assert f"| {100 * (1.04 * 0.97 - 1):+.1f} +/- 1.4 % |" in text.replace("| - | ", "| ").split("combined")[1]
    assert convergence.reductions_md(tmp_path / "none.csv") == []


def test_a_knob_measured_on_two_axes_is_summed_once_in_each_budget():
    import convergence

    # the grain size: `grains` varied from the old draft base, `grains-standard` from the standard level
    assert convergence.summed("grains") and not convergence.summed("grains-standard")
    assert convergence.summed("grains", "draft") and not convergence.summed("grains-standard", "draft")
    assert convergence.summed("grains-standard", "standard") and not convergence.summed("grains", "standard")
    assert convergence.summed("timestep", "standard")  # a knob on one axis is summed everywhere


def test_the_scorecard_command_at_the_grain_level_plans_the_axis_scene_and_the_cli_reads_it_alike():
    import convergence

    from campaign.cli.science import scene_overrides
    from campaign.science import scorecard as paper

    command, costs = convergence.level_scorecard(9.0)
    assert set(costs) == set(convergence.LEVEL_CAMPAIGNS) and all(h > 0 for h in costs.values())
    words = command.split()
    scene = scene_overrides([words[i + 1] for i, w in enumerate(words) if w == "--scene"])
    assert scene == convergence.level_scene(9.0) and scene["r_over_d"] == 9.0 and scene["sector"] == 90
    # the command's campaigns are the runs the report priced: the same case keys as the axis' own scene
    only = ("fig2-bronze-depth",)
    mine = paper.paper_spec_data("standard", convergence.level_scene(9.0), None, only=only, replicates=3)
    cli = paper.paper_spec_data(words[words.index("--level") + 1], scene, None, only=only, replicates=3)
    keys = [benchlib.planned_case_keys(parse_spec(d["fig2-bronze-depth"])) for d in (mine, cli)]
    assert keys[0] == keys[1] and len(keys[0]) == 3 * len(mine["fig2-bronze-depth"]["sweep"]["v_c"])
    text = convergence.level_scorecard_md(9.0)
    assert "--replicates 3" in command and f"`{command} --run -j 2`" in text
    assert f"fig2-bronze-depth {costs['fig2-bronze-depth']:.1f}" in text and f"({sum(costs.values()):.0f} core" in text


def test_the_padded_box_timing_pairs_each_own_run_with_the_padded_run_after_it():
    import balance

    rows = [{"case": "c", "grains": 1000, "ranks": 2, "steps": 100, "pair": k, "cut": cut, "loop_s": s, "wall_s": s + 2}
            for k, (own, pad) in enumerate([(30.0, 20.0), (60.0, 21.0), (28.0, 21.0)])
            for cut, s in (("own box", own), ("padded box", pad))]
    text = balance.report_time(pd.DataFrame(rows).assign(**benchlib.provenance()))
    # pair by pair 0.667, 0.35, 0.75: the median ratio, not the ratio of medians (30 / 21 = 0.70)
    assert "loop 0.667 (median; 0.350-0.750)" in text
    assert "| own box | 30.0 (28.0-60.0) | 32.0 |" in text and "| padded box | 21.0 (20.0-21.0) | 23.0 |" in text


def test_a_grain_size_point_short_of_its_seeds_stays_out_of_the_extrapolation_and_is_named():
    import convergence

    rows = []
    for x, seeds in ((4.5, 3), (6.0, 3), (9.0, 3), (12.0, 1)):
        for seed in range(1, seeds + 1):
            for v_c in (1.0, 3.0, 5.0):
                d = 0.08 - 0.1 / x + 0.001 * seed + (0.05 if x == 12.0 else 0.0)  # R/d 12's one seed far off
                rows.append({"study": "grains-standard", "subject": "sphere", "value": str(x), "x": x, "seed": seed,
                             "v_c": v_c, "n_grains": 1000, "core_s": 1.0, "bed_core_s": 1.0, "flags": "",
                             **{q: (d * v_c if q == "d" else 0.05) for q in convergence.QUANTITIES}})
    text = "\n".join(convergence.real_beads_md(convergence.summarise(pd.DataFrame(rows))))
    assert "Not in the fit until they have every seed (3): sphere R/d 12 (1 seed so far)." in text
    d_rows = [line for line in text.splitlines() if line.startswith("| sphere | 3 | d |")]
    assert d_rows and all("| 3 |" in line for line in d_rows)  # three points: 4.5, 6 and 9, not the lone seed


def test_a_point_of_one_seed_is_shown_but_not_judged_converged_against():
    import convergence

    ax = convergence.AXES["grains-standard"]
    s = pd.DataFrame([{"x": 6.0, "value": "6.0", "n": 3, "d_mean": 5.0, "d_se": 0.05},
                      {"x": 9.0, "value": "9.0", "n": 3, "d_mean": 5.05, "d_se": 0.05},
                      {"x": 12.0, "value": "12.0", "n": 1, "d_mean": 9.0, "d_se": float("nan")}])
    vd = convergence.verdict(ax, s, "d")
    assert vd["converged"] and vd["last"] == 5.05  # 6 and 9 agree; 12's lone seed is not a point to agree with
    assert not convergence.verdict(ax, s.assign(n=3, d_se=0.05), "d")["converged"]  # with its scatter it is judged


def test_the_settle_rule_pairs_each_case_and_seed_of_both_rules():
    import settle_rule

    def rows(d, key):
        return pd.DataFrame([{"source": "convergence.csv", "study": "grains-standard", "value": "6.0", "variant": None,
                              "seed": s, "v_c": 3.0, "d": x, "t_c": 0.05, "a_peak": 300.0, "a_stop": 20.0,
                              "bed_core_s": 100.0 * s, "case_key": f"{key}{s}"} for s, x in zip((1, 2, 3), d)])

    old, new = rows((0.050, 0.052, 0.054), "a"), rows((0.051, 0.052, 0.0567), "b").iloc[:2]  # seed 3 not yet new
    (r,) = settle_rule.paired(old, new).to_dict("records")
    assert r["point"] == "grains-standard R/d 6" and r["seeds"] == 2
    assert r["d"] == pytest.approx(1.0) and r["d_se"] == pytest.approx(1.0)  # +2 % and 0 %: mean 1, SE 1
    assert r["t_c"] == 0.0 and r["bed_core_s_old"] == 150.0
    assert settle_rule.fmt(3.0, 1.0) == "+3.0 +/- 1.0 % *" and settle_rule.fmt(1.0, 1.0) == "+1.0 +/- 1.0 %"


def test_the_settle_rule_lists_the_refined_beds_of_the_new_rule_and_their_steps(tmp_path):
    import json

    import settle_rule

    def bed(name, zones, text):
        d = tmp_path / "study" / name
        d.mkdir(parents=True)
        (d / "params.json").write_text(json.dumps({"params": {"zones": zones, "seed": 2, "min_settle_steps": 1000}}))
        (d / "stdout.txt").write_text(text)

    new = [{"n_grains_estimate": 100, "settle_ke": 1e-13}, {"n_grains_estimate": 300, "settle_ke": 1.6e-12}]
    loop = "Loop time of 10.0 on 2 procs for 2500 steps with 400 atoms\n"
    bed("bed-a", new, loop + "CAMPAIGN settled step 2500 ke_mean 1e-14\n")
    bed("bed-b", [{"n_grains_estimate": 100}, {"n_grains_estimate": 300}], "CAMPAIGN settled step 9000\n")  # old rule
    bed("bed-c", new, loop)  # not settled (yet)
    bed("bed-d", [], "CAMPAIGN settled step 2000\n")  # homogeneous
    (b,) = settle_rule.refined_beds(tmp_path).to_dict("records")
    assert b == {"bed": "study/bed-a", "grains": 400, "seed": 2, "settled_step": 2500, "min_steps": 1000,
                 "core_s": 20.0}
    assert "median 2.50x over 1 beds" in settle_rule.beds_report(settle_rule.refined_beds(tmp_path))


def test_the_settle_floor_reads_where_the_rule_stops_and_what_follows():
    import settle_floor

    trace = pd.DataFrame({"step": [100, 200, 300, 400, 500, 600], "grains": [10] * 6,
                          "ke": [50.0, 8.0, 0.5, 3.0, 0.2, 0.4]})  # a grain's energy over the threshold: x1 (10 J)
    f = settle_floor.floor_of(trace, threshold=1.0, min_steps=200)
    assert f["first_below"] == 200 and f["checks_after"] == 4 and f["above_again"] == 0  # 0.8 at 200 (8 J / 10)
    assert f["median_after"] == pytest.approx(0.045) and f["max_after"] == pytest.approx(0.3)
    burst = settle_floor.floor_of(trace.assign(ke=[50.0, 5.0, 30.0, 2.0, 20.0, 1.0]), 1.0, 100)
    assert burst["first_below"] == 200 and burst["above_again"] == 2 and burst["max_after"] == pytest.approx(3.0)
    never = settle_floor.floor_of(trace.assign(ke=[50.0] * 6), 1.0, 100)
    assert never["first_below"] is None and never["last"] == pytest.approx(5.0)
    p = settle_floor.bed_of("none", 0.04, 33440)
    assert p.contacts.rolling[0] == 0.0 and settle_floor.bed_of("epsd2", 0.04, 33440).contacts.rolling_model == "epsd2"
    assert p.max_settle_steps == p.min_settle_steps + 33440 and max(p.grain_bins)[0] == pytest.approx(1.928e-3, rel=1e-3)


def test_a_variant_whose_runs_are_another_s_is_not_compared_again():
    """A variant whose change a bed has no room for runs the same decks as the reference (or as a variant compared
    before it): its identical rows at that speed are no comparison, and not a second count of one."""
    import refinement

    study = refinement.Study("s", "x.toml", (1, 2), {"ref": {}, "a": {"k": 1}, "b": {"k": 2}}, "ref", "")
    rows = []
    for variant, shift in (("ref", {1.0: 0.0, 5.0: 0.0}), ("a", {1.0: 0.1, 5.0: 0.2}), ("b", {1.0: 0.1, 5.0: 0.0})):
        for v in (1.0, 5.0):
            for seed in (1, 2):
                rows.append({"variant": variant, "v_c": v, "seed": seed,
                             **{q: 1.0 + 0.01 * seed + shift[v] for q in refinement.QUANTITIES}})
    cmp = refinement.compare(pd.DataFrame(rows), study)
    # a differs at both speeds; b is a's runs at 1 m/s (counted once) and the reference's at 5 m/s (no comparison)
    assert sorted(zip(cmp.variant, cmp.v_c)) == [("a", 1.0), ("a", 5.0)]
