"""How a bed's box is cut over MPI ranks: which rank steps which grains (the physics is the deck's, not this).

LIGGGHTS 3.8 cuts the box into equal slabs, in x and y only (the decks' ``processors * * 1``), and Debian's build
has no load balancing (no ``balance`` nor ``fix balance``), so a run goes at the pace of the rank with the most
grains.  A sector's grains sit in a corner of their box, a refined bed's fine cup in the corner of that: on equal
slabs of the bed's own box one rank holds most of them.  Equal slabs of a *larger* box, padded on the sides where
no grain is, put the cuts where the grains are: ``decomposition`` chooses the grid and the padding, the bed's run
passes them to its deck as LIGGGHTS ``-var`` values (``bed.in.j2``: the box and the ``processors`` grid are
``index`` variables whose defaults are the plan's box and LIGGGHTS' own choice), and an impact on the bed reads
the padded box from its restart.

Pure: numbers of a bed's parameters (its box, radius, depth, sector and zones) in, numbers out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BALANCE_RANKS = (2, 4, 16)  # the rank counts ``campaign plan`` prints a bed's balance on
BALANCE_LATTICE = 200  # points a side of the x-y lattice the grains are counted on
GOOD_BALANCE = 0.6  # a rank count is worth asking for while its busiest rank holds at most 1 / 0.6 of an even share
PAD_MAX = 1.0  # a side of the box is padded by at most this many times the box's length along it
PAD_STEPS = 80  # paddings tried a side (and as many box lengths)
PAD_GAIN = 0.02  # the box is padded only if that raises the balance by more than this (else LIGGGHTS' own cut)


def rank_grid(box, ranks: int) -> tuple[int, int]:
    """The (Px, Py) grid LIGGGHTS picks for ``processors * * 1`` on ``box`` (LAMMPS' ProcMap one-level grid: of
    the factorisations Px x Py = ranks, the least sub-domain surface; the first found, Px ascending, on a tie)."""
    xprd, yprd, zprd = box[1] - box[0], box[3] - box[2], box[5] - box[4]
    best = None
    for px in range(1, ranks + 1):
        if ranks % px:
            continue
        py = ranks // px
        surf = xprd * yprd / px / py + xprd * zprd / px + yprd * zprd / py
        if best is None or surf < best[0]:
            best = (surf, px, py)
    return best[1], best[2]


def grain_map(p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, grains): the lattice over the bed's box and the grains each point stands for.

    A column at radius r (inside the bed and its sector) holds each zone's grains over the heights that zone fills
    there (a refined bed's cups, finest first, each from its bottom up to the next finer one's), at the zone's mean
    number density; a homogeneous bed, one zone."""
    x0, x1, y0, y1 = p.box[:4]
    n = BALANCE_LATTICE
    x = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    y = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    xx, yy = np.meshgrid(x, y, indexing="ij")
    r = np.hypot(xx, yy)
    inside = r < p.bed_radius
    if p.sector < 360:  # the sector lies between the planes x = 0 and y = 0 (a half: y >= 0)
        inside &= yy >= 0
        if p.sector <= 90:
            inside &= xx >= 0
    zones = [(z.radius, z.z_bottom, z.n_grains_estimate) for z in p.zones] or [(p.bed_radius, 0.0, p.n_grains_estimate)]
    heights, top = [], np.full(r.shape, p.bed_depth)
    for k, (radius, z_bottom, _) in enumerate(zones):
        mine = inside & ((r < radius) | (k == len(zones) - 1))
        h = np.where(mine, np.maximum(top - (0.0 if k == len(zones) - 1 else z_bottom), 0.0), 0.0)
        heights.append(h)
        top = np.where(mine, np.minimum(top, 0.0 if k == len(zones) - 1 else z_bottom), top)
    grains = sum(g * h / h.sum() for (_, _, g), h in zip(zones, heights) if h.sum() > 0)
    return x, y, np.asarray(grains, dtype=float)


def balance_on(x, y, weights, box, grid) -> float:
    """An even share over the busiest rank's of ``weights`` at the points (x, y), on the ``grid`` of equal slabs of
    ``box`` (each point on the rank whose slab holds it, as LIGGGHTS assigns a grain)."""
    px, py = grid
    ix = np.clip(np.floor((np.asarray(x) - box[0]) / (box[1] - box[0]) * px).astype(int), 0, px - 1)
    iy = np.clip(np.floor((np.asarray(y) - box[2]) / (box[3] - box[2]) * py).astype(int), 0, py - 1)
    per_rank = np.bincount((ix * py + iy).ravel(), weights=np.asarray(weights, float).ravel(), minlength=px * py)
    return float(per_rank.mean() / per_rank.max()) if per_rank.max() > 0 else 1.0


def _balance_of(x, y, grains, box, grid) -> float:
    """``balance_on`` of the lattice's grains (``grain_map``)."""
    xx, yy = np.meshgrid(x, y, indexing="ij")
    return balance_on(xx, yy, grains, box, grid)


def rank_balance(p, ranks: int, box=None, grid=None) -> float:
    """A bed's grains over ``ranks`` MPI ranks: an even share over the busiest rank's share (1: balanced), on equal
    slabs of ``box`` (default: the bed's own) cut ``grid`` (default: LIGGGHTS' choice for that box)."""
    box = tuple(p.box) if box is None else tuple(box)
    grid = rank_grid(box, ranks) if grid is None else tuple(grid)
    x, y, grains = grain_map(p)
    return _balance_of(x, y, grains, box, grid)


def _pad_axis(centres, mass, lo, hi, slabs):
    """(lo', hi') with lo' <= lo and hi' >= hi whose ``slabs`` equal slabs hold the most even shares of the
    marginal ``mass`` at ``centres`` (the least largest slab; the least padding on a tie)."""
    if slabs == 1 or mass.sum() <= 0:
        return lo, hi
    length = hi - lo
    step = length / len(centres)
    edges = np.concatenate([[lo], centres + step / 2])
    cum = np.concatenate([[0.0], np.cumsum(mass)])
    pads = np.linspace(0.0, PAD_MAX * length, PAD_STEPS + 1)
    a = lo - pads[:, None]  # (pads, 1)
    b = hi + pads[None, :]  # (1, pads)
    k = np.arange(slabs + 1)[:, None, None]
    cuts = a[None] + k * (b - a)[None] / slabs  # (slabs + 1, pads, pads)
    filled = np.interp(cuts, edges, cum)
    largest = np.diff(filled, axis=0).max(axis=0)
    padding = pads[:, None] + pads[None, :]
    best = np.lexsort((padding.ravel(), np.round(largest.ravel() / cum[-1], 6)))[0]
    i, j = np.unravel_index(best, largest.shape)
    return float(a[i, 0]), float(b[0, j])


@dataclass(frozen=True)
class Decomposition:
    """How ``ranks`` ranks cut a bed: the grid, the box whose equal slabs they are, and the grains' balance."""

    ranks: int
    grid: tuple[int, int]
    box: tuple[float, ...]  # the bed's own box, or one padded where no grain is
    balance: float
    padded: bool  # False: LIGGGHTS' own cut of the bed's box (nothing passed to the deck)

    def deck_variables(self) -> dict[str, str]:
        """The LIGGGHTS ``-var`` values that make the bed deck cut its box this way (none if not padded)."""
        if not self.padded:
            return {}
        return {"px": str(self.grid[0]), "py": str(self.grid[1]),
                **{name: repr(float(v)) for name, v in zip(("box_xlo", "box_xhi", "box_ylo", "box_yhi"), self.box)}}


def decomposition(p, ranks: int) -> Decomposition:
    """The cut of a bed over ``ranks`` that balances its grains best: of every grid Px x Py = ranks, each with its
    box padded axis by axis to even out the grains' marginal along it, the best balance on the lattice; LIGGGHTS'
    own cut of the unpadded box unless padding gains more than ``PAD_GAIN``."""
    box = tuple(p.box)
    own_grid = rank_grid(box, ranks)
    x, y, grains = grain_map(p)
    own = Decomposition(ranks, own_grid, box, _balance_of(x, y, grains, box, own_grid), False)
    if ranks == 1 or grains.sum() <= 0:
        return own
    best = own
    for px in range(1, ranks + 1):
        if ranks % px:
            continue
        py = ranks // px
        xlo, xhi = _pad_axis(x, grains.sum(axis=1), box[0], box[1], px)
        ylo, yhi = _pad_axis(y, grains.sum(axis=0), box[2], box[3], py)
        padded_box = (xlo, xhi, ylo, yhi, *box[4:])
        bal = _balance_of(x, y, grains, padded_box, (px, py))
        if bal > best.balance + (PAD_GAIN if best is own else 0.0):
            best = Decomposition(ranks, (px, py), padded_box, bal, True)
    return best


def ranks_worth_asking(p, candidates=(1, 2, 4, 8, 16)) -> int:
    """The most of ``candidates`` ranks on which the bed's balance (as ``decomposition`` cuts it) is
    ``GOOD_BALANCE`` or better."""
    return max(c for c in candidates if c == 1 or decomposition(p, c).balance >= GOOD_BALANCE)
