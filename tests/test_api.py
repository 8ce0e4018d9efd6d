"""The notebook API on a real tiny campaign with replicate beds (two seeds)."""

import math

import pytest
from conftest import LIGGGHTS_MARKS, REPO, campaign_cli

pytestmark = LIGGGHTS_MARKS


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    root = tmp_path_factory.mktemp("api")
    (root / "runs").mkdir()
    text = (REPO / "campaigns" / "tiny.toml").read_text().replace("seed = 7\n", "")
    text = text.replace("g_eff = [9.81]", "g_eff = [9.81]\nseed = [7, 8]")
    (root / "tiny.toml").write_text(text)
    return root / "tiny.toml"


def test_the_campaign_object_plans_runs_and_reads(replicated):
    import campaign

    c = campaign.Campaign(replicated)
    plan = c.plan()
    assert (plan.kind == "bed").sum() == 2 and (plan.kind == "impact").sum() == 6
    assert set(c.status()["state"]) == {"pending"}
    job = c.run(jobs=2, wait=False)  # a notebook goes on while it runs
    summary = job.result(timeout=1200)
    assert job.done() and len(summary["attempted"]) == 8
    st = c.status()
    assert st.attrs["counts"] == {"done": 8} and st.label.str.contains(" s8").any()
    before = {p: p.stat().st_mtime_ns for p in c.dir.rglob("*") if p.is_file()}
    df = c.results()
    assert len(df) == 6 and sorted(set(df.seed)) == [7, 8] and df.attrs["units"]["t_c"] == "s"
    assert "steel-sphere-1.3_v2_g9.81_s8" in set(df["case"])
    assert c.history(df.iloc[0]).equals(c.history(df.iloc[0]["case"]))  # a row of results() names its history
    indexed = c.results(index=True)
    assert indexed.index.names == ["impactor", "v_c", "g_eff", "seed"] and len(indexed.loc["steel-sphere-1.3"]) == 6
    assert indexed.attrs["units"]["d"] == "m"
    per = c.results(per_case=True)
    assert len(per) == 3 and (per.n_runs == 2).all() and per.d_sd.map(math.isfinite).all()
    assert per.attrs["units"]["d_sd"] == "m"
    h = c.history("steel-sphere-1.3_v2_g9.81_s8")
    assert {"t", "depth", "v", "a", "F", "ke_grains"} <= set(h.columns) and h.attrs["units"]["a"] == "m/s^2"
    assert h.equals(c.history(("steel-sphere-1.3", 2.0, 9.81, 8)))
    with pytest.raises(campaign.errors.SpecError, match="finished: steel-sphere-1.3_v1_g9.81_s7"):
        c.history("steel-sphere-1.3_v9_g9.81_s7")
    with pytest.raises(campaign.errors.SpecError, match="a tuple of"):
        c.history(("steel-sphere-1.3", 2.0))
    assert {p: p.stat().st_mtime_ns for p in c.dir.rglob("*") if p.is_file()} == before  # reads wrote nothing
    p = campaign_cli("results", replicated, "--per-case", check=True)
    assert "d_sd" in p.stdout and p.stdout.count("steel-sphere-1.3") == 3


def test_units_are_hdf5_attributes(replicated, tmp_path):
    import h5py

    campaign_cli("run", replicated, "-j", "2", check=True)  # (done already when the test above ran)
    campaign_cli("results", replicated, "--h5", tmp_path / "r.h5", check=True)
    with h5py.File(tmp_path / "r.h5") as h5:
        g = next(iter(h5["runs"].values()))
        assert g["t"].attrs["units"] == "s" and g["F"].attrs["units"] == "N"
        # every column of the history, each with its unit
        assert {"t", "depth", "v", "a", "t_a", "F", "ke_grains", "overlap_max", "dt_over_rayleigh",
                "dt_over_hertz"} <= set(g) and g["ke_grains"].attrs["units"] == "J"
        assert '"d": "m"' in g.attrs["units"]

