#!/usr/bin/env python3
"""The tool's own cost: `campaign run` against bare `liggghts -in` on the same decks, and -j 2 against -j 1.

    .venv/bin/python bench/overhead.py [--repeat 3] [--spec campaigns/demo.toml --spec ...] [--spec-repeat 2]
                                       [--work DIR]

1. The runner's overhead: a tiny campaign (R/d = 3, one bed, four impacts) run by `campaign run -j 1` in a fresh
   folder, then the same decks, copied from its run folders, by `liggghts -in` one after the other on the ranks the
   runner gave each; the ratio of the wall times is what planning, folders, checks, reduction and digests cost.
   --repeat times.
2. The scheduler's efficiency on each --spec (default: the demo, and Fig. 2's campaign at the tiny level,
   `fig2-tiny`: the same 8 speeds, on 2 beds, in seconds): the whole campaign from scratch with -j 1, then with -j 2 (the
   scheduler chooses every run's ranks, run/schedule.py); efficiency T(-j 1) / (2 T(-j 2)), beds included.
   --spec-repeat times, each ratio taken within its repeat.

Medians of repeats.  Run it on an otherwise idle machine.  Writes bench/results/overhead.md and overhead.csv.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

import benchlib

from campaign.kinds import kind_of, load_params
from campaign.machine import Machine
from campaign.model.spec import load_spec

TINY = """name = "overhead"
fidelity = "tiny"
[bed]
material = "glass-beads"
container = "pvc-bucket"
seed = 5
[scene]
r_over_d = 3.0
[sweep]
impactor = ["steel-sphere-1.3"]
v_c = [1.0, 2.0, 3.0, 4.0]
"""
FIG2 = benchlib.ROOT / "campaigns" / "paper" / "fig2-bronze-depth.toml"


def campaign(*args) -> float:
    t0 = time.time()
    subprocess.run([str(Path(sys.executable).parent / "campaign"), *map(str, args)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.time() - t0


def bare(cdir: Path, work: Path) -> float:
    """Seconds of the campaign's decks run by liggghts -in directly, beds first."""
    machine = Machine.from_env()
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    total = 0.0
    for kind in ("bed", "impact"):
        for src in sorted(cdir.glob(f"{kind}-*")):
            dst = work / src.name
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("*.restart", "*.dump", "history.txt", "log.*",
                                                                      "stdout.txt", "status.json", "result.json",
                                                                      "bed.json", "snapshots"))
            ranks = json.loads((src / "status.json").read_text()).get("ranks", 1)
            t0 = time.time()
            subprocess.run(machine.command(f"in.{kind}", ranks), cwd=dst, check=True, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            total += time.time() - t0
            if kind == "bed":  # the runner measures the surface after the bed: reduce it the same way
                kind_of("bed").reduce(dst, load_params(src))
    return total


def ranks_used(cdir: Path) -> str:
    """How the runs of a campaign folder ran: '<bed ranks> bed(s); impacts on <ranks>...'."""
    out = []
    for kind in ("bed", "impact"):
        ranks = [json.loads(p.read_text()).get("ranks", 1) for p in sorted(cdir.glob(f"{kind}-*/status.json"))]
        out.append(f"{kind}s on " + "/".join(map(str, ranks)))
    return "; ".join(out)


def fresh(cdir: Path) -> None:
    for d in cdir.glob("*-*"):
        shutil.rmtree(d)


def overhead_rows(work: Path, repeat: int) -> list[dict]:
    rows = []
    for k in range(repeat):
        shutil.rmtree(work, ignore_errors=True)
        (work / "runs").mkdir(parents=True)
        spec = work / "overhead.toml"
        spec.write_text(TINY)
        t1 = campaign("run", spec, "-j", "1", "--progress", "plain", "--runs", work / "runs")
        b = bare(work / "runs" / "overhead", work / "bare")
        rows.append({"what": "overhead", "spec": "tiny R/d 3", "repeat": k, "campaign_j1_s": t1, "bare_s": b,
                     "overhead_ratio": t1 / b})
        print(rows[-1], flush=True)
    return rows


def efficiency_rows(spec: Path, work: Path, repeat: int) -> list[dict]:
    name = load_spec(spec).name
    rows = []
    for k in range(repeat):
        root = work / "eff"
        shutil.rmtree(root, ignore_errors=True)
        root.mkdir(parents=True)
        t1 = campaign("run", spec, "-j", "1", "--progress", "plain", "--runs", root, "--yes")
        fresh(root / name)
        t2 = campaign("run", spec, "-j", "2", "--progress", "plain", "--runs", root, "--yes")
        shown = benchlib.shown_command([str(spec)])
        rows.append({"what": "efficiency", "spec": shown if shown != "DIR" else name, "repeat": k,
                     "campaign_j1_s": t1, "campaign_j2_s": t2, "efficiency_j2": t1 / (2 * t2),
                     "ranks_j2": ranks_used(root / name)})
        print(rows[-1], flush=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="repeats of the runner's overhead")
    ap.add_argument("--spec", action="append", default=None, help="a campaign to measure -j 2 on (again for more)")
    ap.add_argument("--spec-repeat", type=int, default=2, help="repeats of each --spec")
    ap.add_argument("--work", default="/tmp/campaign-overhead")
    ap.add_argument("--from-csv", action="store_true", help="only write overhead.md again from overhead.csv")
    args = ap.parse_args()
    if args.from_csv:
        rows = pd.read_csv(benchlib.RESULTS / "overhead.csv").to_dict("records")
        first = rows[0]
        text = report([{**r, "spec": "fig2-tiny" if r["spec"] == "DIR" else r["spec"]} for r in rows], args)
        (benchlib.RESULTS / "overhead.md").write_text(
            f"# The tool's own cost\n\nMade by `.venv/bin/python {first['command']}` at commit `{first['commit'][:12]}` "
            f"on {first['host']}, {first['liggghts']}, {first['date']} (this page written again from its overhead.csv "
            "by `bench/overhead.py --from-csv`).\n\n" + text)
        return 0
    work = Path(args.work)
    specs = [Path(s) for s in args.spec] if args.spec else None
    if specs is None:
        fig2 = work / "fig2-tiny.toml"
        work.mkdir(parents=True, exist_ok=True)
        fig2.write_text(FIG2.read_text().replace('fidelity = "draft"', 'fidelity = "tiny"')
                        .replace('name = "paper-fig2"', 'name = "fig2-tiny"'))
        specs = [benchlib.ROOT / "campaigns" / "demo.toml", fig2]
    rows = overhead_rows(work / "tiny", args.repeat)
    for spec in specs:
        rows += efficiency_rows(spec, work, args.spec_repeat)
    benchlib.write_csv(benchlib.RESULTS / "overhead.csv", rows)
    text = report(rows, args)
    benchlib.write_md(benchlib.RESULTS / "overhead.md", "The tool's own cost", text)
    print(text)
    return 0


def report(rows: list[dict], args) -> str:
    over = [r for r in rows if r["what"] == "overhead"]
    body = [f"1. The runner's overhead: a tiny campaign at R/d = 3 (one bed, four impacts), {len(over)} repeat(s).\n",
            "| repeat | campaign run -j 1 (s) | bare liggghts -in (s) | ratio |", "|---|---|---|---|"]
    body += [f"| {r['repeat']} | {r['campaign_j1_s']:.1f} | {r['bare_s']:.1f} | {r['overhead_ratio']:.2f} |" for r in over]
    if over:
        body.append(f"\nMedian: `campaign run` takes {statistics.median(r['overhead_ratio'] for r in over):.2f} x the "
                    "bare decks' time.\n")
    body += ["2. The scheduler's efficiency: each campaign from scratch with -j 1, then with -j 2 on the 2 cores "
             "(run/schedule.py chooses the ranks); efficiency T(-j 1) / (2 T(-j 2)), beds included.\n",
             "| campaign | repeat | -j 1 (s) | -j 2 (s) | efficiency | ranks at -j 2 |", "|---|---|---|---|---|---|"]
    eff = [r for r in rows if r["what"] == "efficiency"]
    body += [f"| {r['spec']} | {r['repeat']} | {r['campaign_j1_s']:.1f} | {r['campaign_j2_s']:.1f} | "
             f"{100 * r['efficiency_j2']:.0f} % | {r['ranks_j2']} |" for r in eff]
    for spec in dict.fromkeys(r["spec"] for r in eff):
        e = [r["efficiency_j2"] for r in eff if r["spec"] == spec]
        body.append(f"\n{spec}: median efficiency of -j 2 {100 * statistics.median(e):.0f} % over {len(e)} repeat(s) "
                    f"({100 * min(e):.0f}-{100 * max(e):.0f} %)."
                    + (" Above 100 %: a run on 2 ranks went more than twice as fast as on one (the bed: settling on "
                       "2 ranks runs faster per core than on one, bench/results/profile.md), which -j 1 cannot use."
                       if statistics.median(e) > 1 else ""))
    return "\n".join(body) + "\n"


if __name__ == "__main__":
    sys.exit(main())
