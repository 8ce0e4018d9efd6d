"""What every benchmark script shares: where runs go, provenance of a result row, running specs.

Bench scripts run as ``.venv/bin/python bench/<script>.py``; Python puts ``bench/`` on the
path, so ``import benchlib`` needs no ``sys.path`` edits, and the package is installed in the
virtual environment.  Long studies keep their runs outside the checkout: ``$CAMPAIGN_RUNS``
(or ``--runs``), else ``runs/`` of the checkout.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import socket
import sys
import time
from pathlib import Path

import pandas as pd

from campaign.errors import SetupError
from campaign.kinds.ranks import BALANCE_RANKS, GOOD_BALANCE, decomposition, ranks_worth_asking
from campaign.machine import Machine
from campaign.model.spec import parse_spec
from campaign.outputs.logstats import run_stats
from campaign.plan import make_plan
from campaign.read.cost import plan_cost
from campaign.read.results import _key
from campaign.run.local import run_campaign
from campaign.rundir.identity import git_commit

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"


def runs_root(override: str | None = None) -> Path:
    if override:
        return Path(override).resolve()
    if os.environ.get("CAMPAIGN_RUNS"):
        return Path(os.environ["CAMPAIGN_RUNS"]).resolve()
    return ROOT / "runs"


def replicate_args(ap, seeds: str) -> None:
    """The options of a bench that re-measures one point on replicate seeds: --seeds, --runs, --jobs."""
    ap.add_argument("--seeds", default=seeds)
    ap.add_argument("--runs", default=None, help="runs folder (default $CAMPAIGN_RUNS, else runs/)")
    ap.add_argument("--jobs", type=int, default=2)


_PROVENANCE: dict | None = None


PATH_OPTIONS = ("--runs", "--cal-runs", "--logs", "--out-dir", "--scratch")  # folders of one machine: shown as DIR


def _shown_path(a: str) -> str:
    """A path as a result names it: relative to the checkout if in it, else DIR (a folder of one machine)."""
    p = Path(a)
    if not p.is_absolute():
        return a
    try:
        return p.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return "DIR"


def shown_command(argv: list[str]) -> str:
    """The command line as a result names it: paths in the checkout relative, each folder of this machine's DIR."""
    args, out = list(argv[1:]), [_shown_path(argv[0])]
    for k, a in enumerate(args):
        key = a.split("=", 1)[0]
        if key in PATH_OPTIONS and "=" in a:
            out.append(f"{key}=DIR")
        elif k and args[k - 1] in PATH_OPTIONS:
            out.append("DIR")
        else:
            out.append(shlex.quote(_shown_path(a)))
    return " ".join(out)


def provenance() -> dict:
    """commit, LIGGGHTS version, host, command line and date: carried by every result row."""
    global _PROVENANCE
    if _PROVENANCE is None:
        try:
            version = Machine.from_env().version()
        except SetupError:
            version = "unknown"
        _PROVENANCE = {"commit": git_commit() or "unknown", "liggghts": version,
                       "host": f"{socket.gethostname()} ({os.cpu_count()} cores, {platform.machine()})",
                       "command": shown_command(sys.argv),
                       "date": time.strftime("%Y-%m-%d")}
    return dict(_PROVENANCE)


def write_results(name: str, df, report) -> int:
    """Stamp the rows with their provenance, write bench/results/<name>.csv and the ``report(df)`` markdown
    beside it, print the markdown; 1 (and nothing written) when there are no rows."""
    if df.empty:
        print("nothing measured yet")
        return 1
    df = df.assign(**provenance())
    RESULTS.mkdir(parents=True, exist_ok=True)
    df.to_csv(RESULTS / f"{name}.csv", index=False)
    text = report(df)
    (RESULTS / f"{name}.md").write_text(text)
    print(text)
    return 0


def header(title: str) -> str:
    """The first lines of a results markdown file: what made it, where and when."""
    p = provenance()
    return (f"# {title}\n\nMade by `.venv/bin/python {p['command']}` at commit `{p['commit'][:12]}` on {p['host']}, "
            f"{p['liggghts']}, {p['date']}.\n")


def run_spec_dict(data: dict, root: Path, jobs: int, log=print, source: str = "bench") -> dict:
    """Run a spec given as a dict (resumable: what is done is skipped); returns the runner's summary."""
    spec = parse_spec(data, source=source)
    return run_campaign(spec, root, Machine.from_env(), jobs=jobs, log=log)


def cost_of(run_dir: Path) -> dict:
    """Core-seconds and particle-steps of a finished run, from LIGGGHTS' own loop timings."""
    return run_stats(run_dir)


def write_csv(path: Path, rows: list[dict]) -> Path:
    """Result rows to CSV, each with the provenance columns (commit, liggghts, host, command, date)."""
    prov = provenance()
    pd.DataFrame([{**r, **prov} for r in rows]).to_csv(path, index=False)
    return path


def write_md(path: Path, title: str, body: str) -> Path:
    """A results markdown file that starts with what made it (``header``)."""
    Path(path).write_text(header(title) + "\n" + body.rstrip("\n") + "\n")
    return path


# ------------------------------------------------------------------ rows that outlive their run folders

def case_key(impact_params, bed_params) -> str:
    """A short digest of what an impact is, whatever the LIGGGHTS version or machine that runs it: the
    impact's and its bed's parameters (``campaign.read.results``' key, by which results select runs)."""
    return hashlib.sha256(_key(impact_params.to_dict(), bed_params.to_dict()).encode()).hexdigest()[:16]


def planned_case_keys(spec) -> dict[tuple[float, int], str]:
    """(v_c, seed) -> case_key of every impact a spec plans (one impactor and g_eff a spec, as a study's)."""
    plan = make_plan(spec, "any")
    out = {}
    for b in plan.beds:
        for k in b.impacts:
            pi = plan.impacts[k]
            coords = (round(float(pi.case.v_c), 6), int(pi.case.seed))
            if coords in out:
                raise ValueError(f"{spec.name}: two impacts at v_c {coords[0]} seed {coords[1]}")
            out[coords] = case_key(pi.params, b.params)
    return out


def keep_committed(fresh, committed_csv: Path, planned: dict[tuple, str], coords: list[str],
                   legacy: bool = False):
    """The fresh rows (of runs on disk) plus the committed rows of planned cases that are not on disk now
    (a later session on a new machine keeps what an earlier one measured; each row says its commit, host and
    date).  A committed row stands for a case only if its ``case_key`` is the case's as planned now (the same
    impact and bed parameters); with ``legacy``, a row written before rows had keys stands for the case at
    its coordinates (valid only while the points' definitions are those that measured them)."""
    def coord(r):
        return tuple(round(float(r[c]), 6) if c == "v_c" else (int(r[c]) if c == "seed" else str(r[c]))
                     for c in coords)

    have = {coord(r) for _, r in fresh.iterrows()} if len(fresh) else set()
    if not Path(committed_csv).exists():
        return fresh
    old = pd.read_csv(committed_csv, dtype={"value": str})
    if not set(coords) <= set(old.columns):
        return fresh
    kept = []
    for _, r in old.iterrows():
        c = coord(r)
        key = planned.get(c)
        if key is None or c in have:
            continue
        rk = r.get("case_key")
        if (isinstance(rk, str) and rk == key) or (legacy and not isinstance(rk, str)):
            kept.append({**r.to_dict(), "case_key": key})
            have.add(c)
    if not kept:
        return fresh
    return pd.concat([fresh, pd.DataFrame(kept)], ignore_index=True) if len(fresh) else pd.DataFrame(kept)


def plan_core_hours(spec) -> tuple[float, int]:
    """(core-hours, largest bed's grains) of a spec by ``campaign plan``'s cost model."""
    plan = make_plan(spec, "any")
    core_s = plan_cost(plan, Machine(), None, "any").core_seconds
    return core_s / 3600, max(b.params.n_grains_estimate for b in plan.beds)


def submit_lines(spec, path_name: str) -> str:
    """How a cluster spec is submitted, with the MPI ranks a run is worth: the most ranks (of 1-16) at which every
    bed's grains are balanced ``GOOD_BALANCE`` or better over them (``campaign.kinds.ranks.decomposition``), and the
    worst bed's balance on 2 / 4 / 16 ranks."""
    beds = [b.params for b in make_plan(spec, "any").beds]
    ranks = min(ranks_worth_asking(p) for p in beds)
    worst = min(beds, key=lambda p: decomposition(p, max(BALANCE_RANKS)).balance)
    shares = " / ".join(f"{decomposition(worst, n).balance:.2f}" for n in BALANCE_RANKS)
    return (f"  campaign submit bench/specs/{path_name} --scheduler slurm --ranks-per-run {ranks}\n"
            f"({ranks} ranks: its beds' grains are {shares} balanced on {' / '.join(map(str, BALANCE_RANKS))} ranks,\n"
            f"LIGGGHTS 3.8 cutting the box in equal slabs without load balancing, the bed's box padded where\n"
            f"no grain is so that the slabs fall where the grains are; {ranks} is the most at {GOOD_BALANCE:g} or better)\n")


def rows_made_by(df) -> str:
    """A line saying which commits and dates measured the rows of a report grown across sessions."""
    if df.empty or not {"commit", "date"} <= set(df.columns):
        return ""
    parts = [f"{n} at `{str(c)[:12]}` ({d})" for (c, d), n in df.groupby(["commit", "date"], sort=False).size().items()]
    return ("Rows: " + "; ".join(parts) + " (the commit and date each row was collected from its runs; a row whose "
            "runs are no longer on disk is kept from the committed CSV while its case is planned unchanged).\n")
