#!/usr/bin/env python3
"""Whether a refined bed could build its neighbour lists per grain size: LIGGGHTS' ``neighbor ... multi``.

    .venv/bin/python bench/neighbor_multi.py [--steps 100000] [--work DIR]

A refined bed's neighbour bins follow its coarsest grains (``neighbor ... bin``: one set of bins, half the largest
cutoff), so its fine grains search more bins than their own size needs (docs/scene-model.md: the graded bed stepped
at 1.6e6 particle-steps a core-second against 2.3e6 for the one-step bed).  ``neighbor ... multi`` bins by atom type,
each type's stencil from its own cutoffs: the lever would be each zone's grains an atom type of its own.  This pours
the same small bed of two grain sizes, each size its own type (d 2 and 4 mm, 70 / 30 % by number, the product's
Hertz contacts with tangential history, restitution 0.5 so that it comes to rest soon), once with ``bin`` and once with ``multi``, on one rank, and reads what
LIGGGHTS says of each: its neighbour pairs, its loop time and where the grains came to rest (the height of their centre of mass:
a bed whose grains do not touch sinks into the floor).  Writes bench/results/neighbor_multi.{csv,md}.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import tempfile
from pathlib import Path

import pandas as pd

import benchlib
from campaign.machine import Machine

DECK = """\
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region box block -0.02 0.02 -0.02 0.02 -0.001 0.06 units box
create_box 2 box
neighbor 0.0005 {style}
neigh_modify delay 0 every 1 check yes
fix m1 all property/global youngsModulus peratomtype 5e7 5e7
fix m2 all property/global poissonsRatio peratomtype 0.22 0.22
fix m3 all property/global coefficientRestitution peratomtypepair 2 0.5 0.5 0.5 0.5
fix m4 all property/global coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep 2e-6
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix wall_bottom all wall/gran model hertz tangential history primitive type 1 zplane 0.0
fix wall_x0 all wall/gran model hertz tangential history primitive type 1 xplane -0.0195
fix wall_x1 all wall/gran model hertz tangential history primitive type 1 xplane 0.0195
fix wall_y0 all wall/gran model hertz tangential history primitive type 1 yplane -0.0195
fix wall_y1 all wall/gran model hertz tangential history primitive type 1 yplane 0.0195
fix pts1 all particletemplate/sphere 15485863 atom_type 1 density constant 2500 radius constant 0.001
fix pts2 all particletemplate/sphere 15485867 atom_type 2 density constant 2500 radius constant 0.002
fix pdd all particledistribution/discrete/numberbased 32452843 2 pts1 0.7 pts2 0.3
region ins block -0.018 0.018 -0.018 0.018 0.002 0.058 units box
fix ins all insert/pack seed 32452867 distributiontemplate pdd insert_every once overlapcheck yes all_in yes &
vel constant 0 0 0 region ins volumefraction_region 0.3
fix integr all nve/sphere
variable z_mean equal xcm(all,z)
thermo_style custom step atoms ke
thermo_modify lost error norm no
thermo {steps}
run {steps}
print "CAMPAIGN z_mean ${{z_mean}}"
"""
STYLES = ("bin", "multi")


def measure(style: str, steps: int, work: Path, machine: Machine) -> dict:
    """Run the deck with neighbour ``style`` in ``work/style`` and read its log."""
    folder = work / style
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "in.multi").write_text(DECK.format(style=style, steps=steps))
    done = subprocess.run(machine.command("in.multi"), cwd=folder, capture_output=True, text=True)
    log = (folder / "log.liggghts").read_text()

    def number(pattern: str) -> float:
        m = re.search(pattern, log)
        return float(m.group(1)) if m else float("nan")

    return {"style": style, "rc": done.returncode, "steps": steps,
            "atoms": number(r"Loop time of \S+ on \d+ procs for \d+ steps with (\d+) atoms"),
            "neighbors": number(r"Total # of neighbors = (\d+)"),
            "builds": number(r"Neighbor list builds = (\d+)"),
            "loop_s": number(r"Loop time of (\S+) on"),
            "z_mean_mm": 1e3 * number(r"(?m)^CAMPAIGN z_mean ([-+.\deE]+)")}


def report(df: pd.DataFrame) -> str:
    rows = "\n".join(f"| {r.style} | {r.rc} | {r.atoms:.0f} | {r.neighbors:.0f} | {r.builds:.0f} | {r.loop_s:.2f} "
                     f"| {r.z_mean_mm:.2f} |" for r in df.itertuples())
    by = df.set_index("style")
    if (df.rc != 0).any():
        raise SystemExit(f"a deck failed: {df.loc[df.rc != 0, 'style'].tolist()} (its log.liggghts; --work DIR keeps it)")
    dropped = bool(by.loc["multi", "neighbors"] == 0 and by.loc["bin", "neighbors"] > 0)
    verdict = ("`multi` stores no neighbour pair at all, with no warning and exit 0: its grains never touch, they "
               "fall through one another and sink into the floor (their centre of mass), and it runs faster only "
               "because it computes no contact. Debian's LIGGGHTS 3.8.0 cannot bin granular grains by size, so a "
               "refined bed's zones stay one atom type binned as `bin` bins them; the lever is closed in this build."
               if dropped else
               "`multi` keeps the contacts here: the lever is open, to be priced on a refined bed.")
    return benchlib.header("Neighbour lists binned by grain size (`neighbor ... multi`)") + f"""
The same small bed of two grain sizes, each its own atom type (d 2 and 4 mm, 70 / 30 % by number, poured loose
into a 4 x 4 cm box and left {int(df.steps.iloc[0]):,} steps), with `neighbor 0.0005 bin` and with
`neighbor 0.0005 multi`, on one rank: what LIGGGHTS printed of each.

| neighbor style | exit | atoms | neighbour pairs | list builds | loop s | height of the grains' centre of mass, mm |
|---|---|---|---|---|---|---|
{rows}

{verdict}
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--work", default=None, help="where the decks run (default: a temporary folder)")
    args = ap.parse_args()
    machine = Machine.from_env()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work) if args.work else Path(tmp)
        df = pd.DataFrame([measure(style, args.steps, work, machine) for style in STYLES])
    return benchlib.write_results("neighbor_multi", df, report)


if __name__ == "__main__":
    raise SystemExit(main())
