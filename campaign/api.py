"""The Python entry points: what the CLI does, for scripts and notebooks."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .spec import Spec, load_spec


def _resolve(spec, runs_root):
    from .runner import find_runs_root

    if isinstance(spec, (str, Path)):
        path = spec
        spec = load_spec(spec)
        root = find_runs_root(path, runs_root)
    else:
        root = Path(runs_root) if runs_root else find_runs_root(spec.source or ".", None)
    return spec, root


def results(spec: Spec | str | Path, runs_root: str | Path | None = None, write_h5: bool = True) -> pd.DataFrame:
    """The derived quantities of a campaign's finished impacts, one row a run.

    Rebuilds ``runs/<name>/results.h5`` from the run folders (unless write_h5 is False).
    """
    from .plan import make_plan
    from .gather import collect, write_hdf5
    from .runner import campaign_dir

    spec, root = _resolve(spec, runs_root)
    plan = make_plan(spec, "any")  # parameters, not names, select the runs: the version does not matter
    cdir = campaign_dir(spec, root)
    if not cdir.is_dir():
        return pd.DataFrame()
    planned = [i.params.to_dict() for i in plan.impacts]
    if spec.run.redo_flagged:
        planned += redo_params(spec, plan, cdir)
    df = collect(cdir, planned=planned)
    if not df.empty:
        redone = {r for r in df.get("redo_of", pd.Series(dtype=str)).fillna("") if r}
        df["superseded"] = df["run"].isin(redone)
    if write_h5:
        write_hdf5(cdir, df)
    return df


def redo_params(spec: Spec, plan, cdir: Path) -> list[dict]:
    """Parameters of the redos of flagged runs: found from the flagged runs on disk (any LIGGGHTS version)."""
    from .plan import make_plan, redo_plans
    from .store import read_json

    out = []
    versions = {(read_json(d / "params.json") or {}).get("liggghts_version") for d in cdir.glob("impact-*")}
    for version in sorted(v for v in versions if v):
        from .runner import flagged_impacts

        vplan = make_plan(spec, version)
        for redo in redo_plans(spec, version, vplan, flagged_impacts(vplan, cdir, version)):
            out += [i.params.to_dict() for i in redo.impacts]
    return out


def report(spec: Spec | str | Path, runs_root: str | Path | None = None, out: str | Path | None = None) -> Path:
    """Write the campaign's HTML report (the paper's analysis) and return its path."""
    from .gather import load_histories
    from .report import write_report
    from .runner import campaign_dir

    spec, root = _resolve(spec, runs_root)
    df = results(spec, root, write_h5=True)
    cdir = campaign_dir(spec, root)
    histories = load_histories(cdir / "results.h5") if (cdir / "results.h5").exists() else {}
    path = Path(out) if out else cdir / "report.html"
    intro = (f"<p>Campaign <b>{spec.name}</b> ({spec.fidelity} level): {len(df)} finished impact(s) of "
             f"{', '.join(i.id for i in spec.impactors)} into {spec.material.id} ({spec.container.id}). "
             f"{spec.description}</p><p>Reference: Goldman &amp; Umbanhowar, Phys. Rev. E 77, 021308 (2008).</p>")
    return write_report(df, histories, path, f"impact-campaign report: {spec.name}", intro)


def impact_dirs_of(spec: Spec | str | Path, runs_root: str | Path | None = None) -> list[Path]:
    """The done impact run folders of a spec's current plan, in sweep order."""
    from .gather import collect
    from .plan import make_plan
    from .runner import campaign_dir

    spec, root = _resolve(spec, runs_root)
    plan = make_plan(spec, "any")
    cdir = campaign_dir(spec, root)
    df = collect(cdir, planned=[i.params.to_dict() for i in plan.impacts]) if cdir.is_dir() else pd.DataFrame()
    return [cdir / r for r in df["run"]] if len(df) else []
