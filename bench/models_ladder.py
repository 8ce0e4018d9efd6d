#!/usr/bin/env python3
"""The cheapest rung: each reduced-order model on the ladder's reference cases, held out from its calibration.

    .venv/bin/python bench/models_ladder.py [--level reference] [--runs DIR]

For each model and each case of bench/ladder.py that the chosen level has run (default: the
converged reference scene, else the finest level with at least four cases): calibrate the model on
the other cases (leave-one-out: fit on the other speeds and seeds), predict the held-out case, and
compare d, t_c, a_peak, a_stop with the DEM's.  The time per case is measured for one case at a time
and for 1,000 cases at once (vectorised).  Writes bench/results/models.csv.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from ladder import LEVELS, NAME, specs

import benchlib

import campaign
from campaign.read.results import collect, load_histories, write_hdf5
from campaign.science import analysis as A
from campaign.science import models as M
from campaign.science.profiles import series_for

ROOT = benchlib.ROOT

QUANT = ("d", "t_c", "a_peak", "a_stop")


MIN_CASES = 4


def finest_results(level: str | None, root, scratch):
    """(level, its done runs' rows, their histories) of the ladder level that answers; the HDF5 file of
    the histories is written to ``scratch`` (the runs' folder is only read)."""
    cdir = root / NAME
    for lv in ([level] if level else ["reference", *reversed(LEVELS)]):
        if not cdir.is_dir():
            break
        mine = set(campaign.results(specs([lv] if lv != "reference" else [])[lv], root)["run"])
        df = collect(cdir)
        df = df[df["run"].isin(mine)].reset_index(drop=True)
        if len(df) >= MIN_CASES and df.arrested.all():
            path = write_hdf5(cdir, df, path=scratch / f"ladder-{lv}.h5")
            return lv, df, load_histories(path)
    raise SystemExit(f"no ladder level with {MIN_CASES} finished cases in {cdir}: run bench/ladder.py first")


def time_per_case(model, consts, cs_one, cs_many) -> tuple[float, float]:
    ones = []
    for _ in range(15):
        t0 = time.perf_counter()
        M.predict(model, consts, cs_one)
        ones.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    M.predict(model, consts, cs_many)
    many = (time.perf_counter() - t0) / len(cs_many)
    return statistics.median(ones), many


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", default=None)
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as scratch:
        level, df, hist = finest_results(args.level, benchlib.runs_root(args.runs), Path(scratch))
    df = df.reset_index(drop=True)
    df["case"] = [f"{i}@{v:g} s{s}" for i, v, s in zip(df.impactor, df.v_c, df.seed)]
    rows = []
    for model in M.MODELS:
        for k in range(len(df)):
            train, test = df.drop(index=k), df.iloc[[k]]
            start = None
            if model == "empirical":
                frows = A.force_at_depths(series_for(train, hist), [0.5, 1.0, 1.5, 2.0, 2.5])
                start = M.empirical_start(A.force_law_fit(frows))
            fit = M.calibrate(model, M.Cases.from_frame(train), {q: train[q].to_numpy() for q in ("d", "t_c")}, start=start)
            cs_test = M.Cases.from_frame(test)
            pred = M.predict(model, fit["constants"], cs_test)
            many = M.Cases.from_frame(pd.concat([test] * 1000, ignore_index=True))
            t_one, t_many = time_per_case(model, fit["constants"], cs_test, many)
            row = {"level": f"model:{model}", "case": test.case.iloc[0], "reference_level": level,
                   "train_rms_error": fit["rms_relative_error"], "time_per_case_s": t_one,
                   "time_per_case_vectorised_s": t_many, "core_s": t_one}
            for q in QUANT:
                dem = float(test[q].iloc[0])
                row[q] = float(pred[q][0])
                row[f"err_{q}"] = abs(row[q] - dem) / abs(dem) if dem and math.isfinite(row[q]) else math.nan
            rows.append(row)
            print(f"{model} held out {row['case']}: " + ", ".join(f"{q} {100 * row[f'err_{q}']:.0f} %" for q in QUANT)
                  + f"; {1e3 * t_one:.1f} ms per case ({1e6 * t_many:.0f} us vectorised)", flush=True)
    out = ROOT / "bench" / "results" / "models.csv"
    benchlib.write_csv(out, rows)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
