"""The local scheduler's decision (pure): longest work first, free cores given to runs that can use them, a short
wait for a wider start at a campaign's tail, fixed ranks when the spec says so."""

from campaign.run.schedule import MIN_GRAINS_PER_RANK, PARALLEL_EFFICIENCY, Work, choose, simulate, wall_seconds

BIG = 10 * MIN_GRAINS_PER_RANK


def names(chosen):
    return [(w.name, r) for w, r in chosen]


def test_a_lone_bed_takes_every_core_it_can_use():
    bed = Work("bed", 400.0, BIG)
    assert names(choose([bed], 2, 2, {"bed": bed})) == [("bed", 2)]
    small = Work("small", 400.0, MIN_GRAINS_PER_RANK - 1)
    assert names(choose([small], 2, 2, {"small": small})) == [("small", 1)]


def test_the_longest_path_starts_first_and_a_bed_counts_its_longest_impact():
    a, b = Work("a", 50.0, BIG), Work("b", 100.0, BIG)
    assert names(choose([a, b], 1, 2, {"a": a, "b": b})) == [("b", 1)]
    bed = Work("bed", 60.0, BIG)
    imp = Work("imp", 80.0, BIG, depends_on="bed")
    every = {w.name: w for w in (a, b, bed, imp)}
    assert names(choose([a, b, bed], 1, 2, every)) == [("bed", 1)]  # 60 + 80 beats 100


def test_as_many_runs_as_cores_start_one_rank_each():
    ws = [Work(f"i{k}", 100.0 + k, BIG) for k in range(3)]
    chosen = names(choose(ws, 2, 2, {w.name: w for w in ws}))
    assert chosen == [("i2", 1), ("i1", 1)]


def test_the_tail_waits_briefly_for_a_wider_start_but_not_long():
    last = Work("last", 100.0, BIG)
    other = Work("other", 100.0, BIG)
    every = {"last": last, "other": other}
    assert choose([last], 1, 2, every, [(other, 1, 3.0)]) == []  # 3 s, then 2 ranks: done at ~58.6 s, not 100
    assert names(choose([last], 1, 2, every, [(other, 1, 60.0)])) == [("last", 1)]  # too long a wait


def test_fixed_ranks_are_kept():
    ws = [Work(f"i{k}", 100.0, BIG) for k in range(3)]
    every = {w.name: w for w in ws}
    assert names(choose(ws, 2, 2, every, fixed_ranks=1)) == [("i0", 1), ("i1", 1)]
    assert names(choose(ws, 2, 2, every, fixed_ranks=2)) == [("i0", 2)]
    assert choose(ws, 1, 2, every, fixed_ranks=2) == []


def test_a_demo_shaped_campaign_keeps_two_cores_busy():
    """One bed and three impacts on 2 cores: the bed on 2 ranks, two impacts side by side, the third on 2 ranks
    (one a core, the third alone would leave a core idle for a whole impact: 75 %)."""
    works = [Work("bed", 600.0, BIG)] + [Work(f"i{k}", 110.0, BIG, "bed") for k in range(3)]
    makespan, log = simulate(works, 2)
    serial = sum(w.core_seconds for w in works)
    assert {(n, r) for n, r, _ in log} == {("bed", 2), ("i0", 1), ("i1", 1), ("i2", 2)}
    assert serial / (2 * makespan) >= PARALLEL_EFFICIENCY - 1e-9
    one_a_core, _ = simulate(works, 2, fixed_ranks=1)
    assert serial / (2 * one_a_core) < 0.75
    assert makespan < one_a_core


def test_wall_seconds_counts_the_parallel_loss():
    w = Work("w", 100.0, BIG)
    assert wall_seconds(w, 1) == 100.0
    assert abs(wall_seconds(w, 2) - 100.0 / (2 * PARALLEL_EFFICIENCY)) < 1e-9


# the time left (read/cost.py): what `status`, `--detailed` and status.html say

def test_a_run_not_started_is_left_its_estimate_and_a_running_one_its_expected_steps_at_its_pace():
    from campaign.read.cost import core_seconds_left

    assert core_seconds_left(100.0, 1000, None, 1) == 100.0
    assert core_seconds_left(100.0, 1000, {"step": None, "elapsed_s": 3.0}, 2) == 94.0  # starting: its estimate
    # 250 of 1000 expected steps in 50 s on 2 ranks: 0.4 core-s a step, 750 steps to go
    assert abs(core_seconds_left(100.0, 1000, {"step": 250, "elapsed_s": 50.0}, 2) - 300.0) < 1e-9
    # past what it was expected to run, it still runs: a tenth more than it has, at its pace
    assert abs(core_seconds_left(100.0, 1000, {"step": 2000, "elapsed_s": 100.0}, 1) - 10.0) < 1e-9


def test_the_wall_time_left_is_the_longer_of_the_spread_work_and_the_longest_chain():
    from campaign.read.cost import eta_seconds

    assert eta_seconds({}, {}, {}, 2) == 0.0
    left = {"bed": 200.0, "a": 50.0, "b": 50.0}
    needs = {"bed": None, "a": "bed", "b": "bed"}
    assert eta_seconds(left, needs, {"bed": 2}, 2) == 150.0  # the bed on 2 ranks (100 s), then an impact (50 s)
    assert eta_seconds(left, needs, {}, 8) == 250.0  # cores do not shorten a chain
    assert eta_seconds({"a": 30.0, "b": 30.0, "c": 30.0}, {}, {}, 1) == 90.0


def test_the_plan_and_the_runner_price_a_run_by_one_rule():
    from pathlib import Path

    from campaign.machine import Machine
    from campaign.model.spec import load_spec
    from campaign.plan import make_plan
    from campaign.read.cost import core_seconds, expected_steps, run_costs

    plan = make_plan(load_spec(Path(__file__).resolve().parents[1] / "campaigns" / "demo.toml"), "unknown")
    m = Machine()
    costs = run_costs(plan, m)
    bed = plan.beds[0].params
    assert costs[0][1] == core_seconds(bed, bed.n_grains_estimate, m)
    imp = plan.impacts[0]
    assert costs[1][1] == core_seconds(imp.params, imp.scene.n_grains, m)
    assert expected_steps(imp.params, m) < imp.params.max_steps  # an impact stops at rest, before its cap
    assert expected_steps(bed, m) > bed.min_settle_steps  # a bed settles after its pour


def test_on_one_core_a_done_bed_s_impacts_go_before_another_bed():
    bed2 = Work("bed2", 60.0, BIG)
    imp = Work("imp", 30.0, BIG, depends_on="bed1")
    every = {"bed1": Work("bed1", 60.0, BIG), "bed2": bed2, "imp": imp}
    assert names(choose([bed2, imp], 1, 1, every)) == [("imp", 1)]
    assert names(choose([bed2, imp], 1, 2, every)) == [("bed2", 1)]  # on two cores the longest path first
