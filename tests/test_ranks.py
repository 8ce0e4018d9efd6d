"""How MPI ranks cut a bed (pure): LIGGGHTS' own grid and its balance, and the padded box that evens a sector's
grains (``campaign.kinds.ranks``); the command that passes it to the deck."""

import math
from types import SimpleNamespace

from campaign.kinds.bed import bed_deck_variables
from campaign.kinds.ranks import decomposition, rank_balance, rank_grid, ranks_worth_asking
from campaign.machine import Machine


def _bed(box, radius=1.0, depth=1.0, sector=360.0, zones=(), grains=100_000):
    """What rank_balance reads of a bed's params."""
    return SimpleNamespace(box=box, bed_radius=radius, bed_depth=depth, sector=sector, zones=zones,
                           n_grains_estimate=grains)


def _refined():
    cup = SimpleNamespace(radius=0.3, z_bottom=0.5, n_grains_estimate=60_000)
    rest = SimpleNamespace(radius=1.0, z_bottom=0.0, n_grains_estimate=40_000)
    return _bed((0.0, 1.0, 0.0, 1.0, 0.0, 3.0), sector=90.0, zones=(cup, rest))


def test_the_rank_grid_is_liggghts_least_surface_one_cut_in_x_and_y_only():
    square = (-1.0, 1.0, -1.0, 1.0, 0.0, 3.0)
    assert [rank_grid(square, n) for n in (1, 2, 4, 8, 16)] == [(1, 1), (1, 2), (2, 2), (2, 4), (4, 4)]
    assert rank_grid((0.0, 4.0, 0.0, 1.0, 0.0, 1.0), 2) == (2, 1)  # the long side is cut


def test_a_whole_bed_is_even_on_a_centred_grid_and_a_quarter_as_its_area_falls():
    whole = _bed((-1.0, 1.0, -1.0, 1.0, 0.0, 3.0))
    assert abs(rank_balance(whole, 2) - 1.0) < 1e-3 and abs(rank_balance(whole, 4) - 1.0) < 1e-3
    quarter = _bed((0.0, 1.0, 0.0, 1.0, 0.0, 3.0), sector=90.0)
    lower = (math.asin(0.5) + 0.5 * math.sqrt(0.75)) / (math.pi / 2)  # the quarter disc's share below y = R/2
    assert abs(rank_balance(quarter, 2) - 0.5 / lower) < 5e-3


def test_a_refined_bed_s_fine_cup_loads_its_rank():
    refined = _refined()
    # the rest's volume: the quarter less the cup over its height; below y = 1/2 the cup entirely and a share of it
    lower = (math.asin(0.5) + 0.5 * math.sqrt(0.75)) / (math.pi / 2)
    quarter, cup_area = math.pi / 4, math.pi * 0.3 ** 2 / 4
    rest_volume = quarter - cup_area * 0.5
    rest_lower = (lower * quarter - cup_area * 0.5) / rest_volume
    busiest = 60_000 + 40_000 * rest_lower
    assert abs(rank_balance(refined, 2) - 50_000 / busiest) < 5e-3
    assert rank_balance(refined, 16) < rank_balance(_bed(refined.box, sector=90.0), 16) / 2


def test_a_whole_bed_centred_on_its_box_is_left_to_liggghts_own_cut():
    whole = _bed((-1.0, 1.0, -1.0, 1.0, 0.0, 3.0))
    for n in (1, 2, 4):
        cut = decomposition(whole, n)
        assert not cut.padded and cut.box == whole.box and cut.grid == rank_grid(whole.box, n)
        assert cut.deck_variables() == {}


def test_a_padded_box_puts_the_cut_where_the_grains_are():
    for bed in (_bed((0.0, 1.0, 0.0, 1.0, 0.0, 3.0), sector=90.0), _refined()):
        cut = decomposition(bed, 2)
        assert cut.padded and cut.balance > 0.97 > rank_balance(bed, 2) + 0.1
        assert cut.balance == rank_balance(bed, 2, cut.box, cut.grid)
        lo_x, hi_x, lo_y, hi_y = cut.box[:4]
        assert lo_x <= bed.box[0] and hi_x >= bed.box[1] and lo_y <= bed.box[2] and hi_y >= bed.box[3]
        assert cut.box[4:] == bed.box[4:]  # only x and y are cut (processors * * 1)
        # the one cut between the two slabs splits the grains in halves: the median of the marginal it is cut along
        (axis,) = [i for i, n in enumerate(cut.grid) if n == 2]
        middle = (cut.box[2 * axis] + cut.box[2 * axis + 1]) / 2
        assert 0.0 < middle < 0.6
    refined = _refined()
    for n in (4, 16):
        assert decomposition(refined, n).balance > rank_balance(refined, n) + 0.1
    assert ranks_worth_asking(refined) == 4  # 0.6 or better on 4 ranks once padded (0.49 on its own box)


def test_the_run_passes_the_cut_to_the_deck_as_liggghts_variables(monkeypatch):
    refined = _refined()
    v = bed_deck_variables(refined, 2)
    assert set(v) == {"px", "py", "box_xlo", "box_xhi", "box_ylo", "box_yhi"}
    cut = decomposition(refined, 2)
    assert (int(v["px"]), int(v["py"])) == cut.grid and float(v["box_ylo"]) == cut.box[2]
    assert bed_deck_variables(_bed((-1.0, 1.0, -1.0, 1.0, 0.0, 3.0)), 2) == {}
    m = Machine(liggghts="/bin/true")
    monkeypatch.setattr(Machine, "binary", lambda self: "/bin/true")
    argv = m.command("in.bed", 1, {"px": "1", "box_ylo": "-0.5"})
    assert argv[-6:] == ["-var", "px", "1", "-var", "box_ylo", "-0.5"]
    assert "-var" not in m.command("in.bed", 1)
