#!/usr/bin/env python3
"""CMA-ES as `campaign calibrate-material` drives it, against ACCES (coexist), on one calibration spec.

    .venv/bin/pip install coexist==0.3.2          # ACCES: the `acces` extra, not needed by the tool itself
    .venv/bin/python bench/optimisers.py [--spec tests/fixtures/calibration/tiny.toml] [--budget 12]
                                         [--popsize 4] [--runs DIR] [--jobs 2]

Both search the spec's free parameters for its targets with the same cost (``calibration.score_point``:
the sum of ((mean over seeds - value) / tolerance)^2) and evaluate every point through the same run store
(``calibration.evaluate``: the real LIGGGHTS, runs named by their inputs), each in its own runs folder so
that neither reuses the other's runs.  Same budget (evaluations), population, initial step (the spec's
sigma0 of each range), start (the middle of the bounds for ACCES, the catalogue's values, where inside
them, for `calibrate-material`) and random seed 1.  ACCES gets a user script (its format: the free
parameters between ``# ACCESS PARAMETERS START / END``, an ``error`` at the end) that evaluates its one
point through the store; ACCES rewrites it and runs it in a fresh interpreter per evaluation (its
``LocalScheduler``), so the points of a generation queue on the store's campaign lock and run one at a
time, while `calibrate-material` hands a generation to the store at once (``--jobs`` processes).  ACCES
stops at its target sigma; here also after the budget (``Access.finished`` wrapped).

Writes bench/results/optimisers.md (and .csv): evaluations, best cost and point, wall time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

import benchlib

from campaign.run.calibrate import calibrate, load_calibration_spec

SPEC = benchlib.ROOT / "tests" / "fixtures" / "calibration" / "tiny.toml"

ACCES_SCRIPT = '''\
# ACCESS PARAMETERS START
import coexist
parameters = coexist.create_parameters(variables={names!r}, minimums={lows!r}, maximums={highs!r},
                                       sigma={sigmas!r})
# ACCESS PARAMETERS END
from dataclasses import replace
from pathlib import Path
from campaign.run.calibrate import evaluate, load_calibration_spec

spec = replace(load_calibration_spec({spec!r}), name={name!r})
x = [(float(parameters.loc[k, "value"]) - lo) / (hi - lo) for k, lo, hi in spec.free]
error = evaluate(spec, [x], spec.seeds, Path({root!r}), 1)[0]["cost"]
'''

ACCES_DRIVER = '''\
import coexist, json, sys, time
budget, popsize = int(sys.argv[1]), int(sys.argv[2])
finished = coexist.Access.finished
def within_budget(self, es):
    done = 0 if self.progress.history is None else len(self.progress.history)
    return done >= budget or finished(self, es)
coexist.Access.finished = within_budget
t0 = time.time()
data = coexist.Access("acces_user_script.py").learn(num_solutions=popsize, target_sigma=0.05, random_seed=1, verbose=1)
print(json.dumps({"wall_s": time.time() - t0, "history": data.results.to_numpy().tolist(),
                  "columns": list(data.results.columns)}))
'''


def run_cma(spec, budget: int, popsize: int, root: Path, jobs: int) -> dict:
    spec = replace(spec, budget=budget, popsize=popsize, name=spec.name + "-cma")
    t0 = time.time()
    record = calibrate(spec, root, jobs, log=lambda m: print(f"[cma] {m}", flush=True))
    wall = time.time() - t0
    evals = record["calibration"]["evaluations"]
    best = min(evals, key=lambda e: e["cost"])
    return {"optimiser": "CMA-ES (cma, calibrate-material)", "evaluations": len(evals), "best_cost": best["cost"],
            "best_point": ", ".join(f"{k} {v:.3g}" for k, v in best["params"].items()),
            "costs": " ".join(f"{e['cost']:.3g}" for e in evals), "wall_s": wall,
            "note": f"--jobs {jobs}; wall includes the best point's re-evaluation on the validation seeds"}


def run_acces(spec, budget: int, popsize: int, root: Path, work: Path) -> dict:
    import coexist  # noqa: F401  (fails early, with the install line, if absent)

    work.mkdir(parents=True, exist_ok=True)
    names = [k for k, _, _ in spec.free]
    lows = [lo for _, lo, _ in spec.free]
    highs = [hi for _, _, hi in spec.free]
    (work / "acces_user_script.py").write_text(ACCES_SCRIPT.format(
        names=names, lows=lows, highs=highs, sigmas=[spec.sigma0 * (hi - lo) for _, lo, hi in spec.free],
        spec=str(spec.source), name=spec.name + "-acces", root=str(root)))
    p = subprocess.run([sys.executable, "-c", ACCES_DRIVER, str(budget), str(popsize)], cwd=work,
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"ACCES failed: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    hist = out["history"]
    cols = out["columns"]
    err = cols.index("error") if "error" in cols else len(cols) - 1
    best = min(hist, key=lambda r: r[err])
    return {"optimiser": f"ACCES (coexist {coexist.__version__})", "evaluations": len(hist), "best_cost": best[err],
            "best_point": ", ".join(f"{k} {v:.3g}" for k, v in zip(names, best)),
            "costs": " ".join(f"{r[err]:.3g}" for r in hist), "wall_s": out["wall_s"],
            "note": "one interpreter per evaluation (LocalScheduler); a generation's points queue on the store's lock"}


def report(df) -> str:
    prov = df.iloc[0]
    lines = ["# Optimisers: CMA-ES as calibrate-material drives it, against ACCES", "",
             f"Made by `{prov['command']}` at commit `{prov['commit'][:12]}` on {prov['host']}, {prov['liggghts']}, "
             f"{prov['date']}. Spec `{prov['spec']}`; the same budget, population, initial step and seed; each "
             "optimiser in its own runs folder (nothing shared).", "",
             "| optimiser | evaluations | best cost | best point | wall (s) | wall per evaluation (s) | costs in order | note |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        lines.append(f"| {r['optimiser']} | {r['evaluations']} | {r['best_cost']:.3g} | {r['best_point']} | "
                     f"{r['wall_s']:.0f} | {r['wall_s'] / r['evaluations']:.1f} | {r['costs']} | {r['note']} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(SPEC))
    ap.add_argument("--budget", type=int, default=12)
    ap.add_argument("--popsize", type=int, default=4)
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    try:
        import coexist  # noqa: F401
    except ImportError:
        print(textwrap.fill("ACCES is not installed: .venv/bin/pip install coexist==0.3.2 (the `acces` extra)"))
        return 2


    spec = load_calibration_spec(args.spec)
    root = benchlib.runs_root(args.runs) / "optimisers"
    rows = [run_cma(spec, args.budget, args.popsize, root, args.jobs),
            run_acces(spec, args.budget, args.popsize, root, root / "acces-work")]
    df = pd.DataFrame(rows).assign(spec=str(Path(args.spec).resolve().relative_to(benchlib.ROOT))
                                   if Path(args.spec).resolve().is_relative_to(benchlib.ROOT) else args.spec)
    return benchlib.write_results("optimisers", df, report)


if __name__ == "__main__":
    sys.exit(main())
