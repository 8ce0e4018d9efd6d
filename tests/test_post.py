import math
from pathlib import Path

import numpy as np
import pytest

from campaign.errors import ReadError
from campaign.outputs.post import HISTORY_COLUMNS, derive, kinematics, read_history, smooth

M, G, R, ZS = 0.2, 9.81, 0.019, 0.15


def synthetic(v_c=2.0, a0=100.0, gap=0.004, dt=1e-4, t_end=0.1, a_of_t=None):
    """Free fall through the gap, then a(t) (default constant a0) until v = 0, then rest."""
    t = np.arange(1, int(t_end / dt) + 1) * dt
    z = np.empty_like(t)
    v = np.empty_like(t)
    F = np.empty_like(t)
    v0 = math.sqrt(v_c**2 - 2 * G * gap)
    zz, vv, tt = ZS + gap, -v0, 0.0
    step = dt / 200
    hit = None
    for k, target in enumerate(t):
        imp = 0.0
        n = 0
        while tt < target - 1e-15:
            if zz > ZS:
                acc = -G
            elif vv < 0:
                hit = tt if hit is None else hit
                acc = a0 if a_of_t is None else a_of_t(tt - hit)
            else:
                acc, vv = 0.0, 0.0
            imp += acc
            n += 1
            vv_new = vv + acc * step
            if zz <= ZS and vv < 0 <= vv_new:
                vv_new = 0.0
            zz += 0.5 * (vv + vv_new) * step
            vv = vv_new
            tt += step
        z[k], v[k] = zz, vv
        F[k] = M * (imp / max(n, 1) + G)
    cols = dict(t=t, z_low=z, v_z=v, F_z=F, ke_grains=np.zeros_like(t), dt_over_rayleigh=np.full_like(t, 0.2),
                dt_over_hertz=np.full_like(t, 0.1), overlap_max=np.zeros_like(t))
    return cols


def test_constant_deceleration_closed_form():
    v_c, a0 = 2.0, 100.0
    q = derive(synthetic(v_c, a0), M, G, ZS, R)
    assert q["impacted"] and q["arrested"]
    assert q["v_c_measured"] == pytest.approx(v_c, rel=1e-3)
    assert q["t_c"] == pytest.approx(v_c / a0, abs=2e-4)
    assert q["d"] == pytest.approx(v_c**2 / (2 * a0), rel=2e-3)
    assert q["a_peak"] == pytest.approx(a0, rel=0.02)
    assert q["a_stop"] == pytest.approx(a0, rel=0.02)


def test_peak_and_stop_of_a_shaped_profile():
    # a jump to 300 decaying to a plateau of 50 (the paper's shape: a_peak early, a_stop at the end)
    shape = lambda s: 50.0 + 250.0 * math.exp(-s / 0.004)
    q = derive(synthetic(3.0, a_of_t=shape, t_end=0.15), M, G, ZS, R)
    assert q["arrested"]
    # the 1 ms smoothing (the accelerometer's bandwidth) rounds the spike, which has a step at contact
    assert 250.0 < q["a_peak"] <= 300.0
    assert q["a_stop"] == pytest.approx(50.0, rel=0.03)
    assert q["t_peak"] < 0.002


def test_never_reaching_the_surface_or_never_stopping():
    q = derive(synthetic(2.0, 100.0, gap=0.1, t_end=0.01), M, G, ZS, R)
    assert not q["impacted"] and math.isnan(q["d"])
    q = derive(synthetic(2.0, 5.0, t_end=0.1), M, G, ZS, R)
    assert q["impacted"] and not q["arrested"] and math.isnan(q["t_c"])


def test_acceleration_is_dv_dt_and_positive_while_decelerating():
    h = synthetic(2.0, 100.0)
    k = kinematics(h, M, G, ZS)
    assert np.allclose(k["a"][1:], np.diff(h["v_z"]) / np.diff(h["t"]))
    during = (k["depth"] > 0.001) & (h["v_z"] < -0.1)
    assert np.all(k["a"][during] > 0)
    # before contact: free fall, a = -g
    assert k["a"][1] == pytest.approx(-G, rel=1e-6)


def test_smooth():
    y = np.array([0, 0, 3, 0, 0], float)
    assert smooth(y, 3).tolist() == [0, 1, 1, 1, 0]
    assert smooth(y, 1).tolist() == y.tolist()
    # a window longer than the series (a contact of 49 samples smoothed over 50): as long as the series, the window
    # cut to it (np.convolve's "same" is as long as the longer of the two)
    short = np.arange(4.0)
    assert smooth(short, 50).tolist() == smooth(short, 4).tolist() == [0.5, 1.0, 1.5, 2.0]


def test_read_history_errors(tmp_path):
    p = tmp_path / "h.txt"
    p.write_text("# t\n1 2\n")
    with pytest.raises(ReadError, match="rows"):
        read_history(p)
    p.write_text("\n".join(" ".join(["1"] * 5) for _ in range(4)))
    with pytest.raises(ReadError, match="columns"):
        read_history(p)
    p.write_text("\n".join(" ".join(["nan"] * len(HISTORY_COLUMNS)) for _ in range(4)))
    with pytest.raises(ReadError, match="NaN"):
        read_history(p)
    with pytest.raises(ReadError):
        read_history(tmp_path / "none.txt")


FIXTURE = Path(__file__).resolve().parent / "fixtures" / "histories"


@pytest.mark.skipif(not FIXTURE.is_dir(), reason="no committed real histories")
def test_real_histories_give_finite_quantities_growing_with_speed():
    import json

    rows = []
    for meta_path in sorted(FIXTURE.glob("*.json")):
        meta = json.loads(meta_path.read_text())
        h = read_history(meta_path.with_suffix(".txt"))
        q = derive(h, meta["mass"], meta["g_eff"], meta["z_surface"], meta["radius"])
        for key in ("d", "t_c", "a_peak", "a_stop"):
            assert math.isfinite(q[key]), (meta_path.name, key)
        assert q["d"] == pytest.approx(meta["expected"]["d"], rel=1e-9)
        rows.append((meta["v_c"], q["d"]))
    rows.sort()
    assert len(rows) >= 2
    assert all(b[1] > a[1] for a, b in zip(rows, rows[1:]))


def test_overshoot_after_arrest():
    import math

    from campaign.outputs.post import overshoot

    # after arrest at t = 0.05 s: a dips to -30 m/s^2 for 4 ms, the impactor rises by 0.2 mm at up to 0.05 m/s
    t = np.arange(0, 0.08, 1e-4)
    a = np.where(t < 0.05, 40.0, np.where(t < 0.054, -30.0, 0.0))
    v = np.where(t < 0.05, -(0.05 - t) * 40.0, np.where(t < 0.054, 0.05 * np.sin(np.pi * (t - 0.05) / 0.004), 0.0))
    depth = 0.06 - np.where(t > 0.05, np.clip((t - 0.05) / 0.004, 0, 1) * 2e-4, 0.0)
    o = overshoot(t, depth, v, t, a, 0.05, 0.05)
    assert o["overshoot_depth"] == pytest.approx(30.0)
    assert o["overshoot_duration"] == pytest.approx(0.004, abs=2e-4)
    assert o["rebound_height"] == pytest.approx(2e-4, rel=0.02)
    assert o["rebound_speed"] == pytest.approx(0.05, rel=0.02)
    assert math.isnan(overshoot(t, depth, v, t, a, math.nan, math.nan)["overshoot_depth"])


def test_overshoot_of_real_histories_is_measured():
    import json
    import math

    for meta_path in sorted(FIXTURE.glob("*.json")):
        meta = json.loads(meta_path.read_text())
        q = derive(read_history(meta_path.with_suffix(".txt")), meta["mass"], meta["g_eff"], meta["z_surface"],
                   meta["radius"])
        for k in ("overshoot_depth", "overshoot_duration", "rebound_speed", "rebound_height"):
            assert math.isfinite(q[k]) and q[k] >= 0, (meta_path.name, k, q[k])


def test_a_slow_creep_after_stopping_is_rest_not_collision():
    """A disk decelerates to a few mm/s, then creeps at 1 mm/s for 60 ms (a slowly yielding bed):
    arrest is where its speed falls below arrest_speed(v_c), not the end of the creep."""
    from campaign.outputs.post import ARREST_SPEED, arrest_speed

    v_c, a0, creep = 2.0, 100.0, -1e-3
    h = synthetic(v_c, a0, t_end=0.1)
    t, v, z = h["t"], h["v_z"].copy(), h["z_low"].copy()
    stop = np.nonzero((t > 0.01) & (v == 0))[0][0]
    v[stop:] = creep
    for k in range(stop, len(t)):
        z[k] = z[k - 1] + creep * (t[k] - t[k - 1])
    v[-1] = 0.0  # and only at the very end a true zero
    h.update(v_z=v, z_low=z)
    q = derive(h, M, G, ZS, R)
    assert arrest_speed(v_c) == ARREST_SPEED and arrest_speed(0.2) == pytest.approx(2e-3)
    assert q["arrested"]
    assert q["t_c"] == pytest.approx(v_c / a0, abs=3e-4)  # not ~0.1 s
    assert q["d"] == pytest.approx(v_c**2 / (2 * a0), rel=5e-3)


def test_case_checks_flag_a_run_that_did_not_do_what_its_case_asks():
    """Named thresholds (kinds.impact): the impactor ended above the surface; a sphere's d under a quarter of the
    paper's predicted depth; its t_c outside a factor 4 of t_0.  A disk's t_c is not checked (Fig. 6: it rises
    from near zero)."""
    from types import SimpleNamespace

    from campaign.kinds.impact import COLLISION_FACTOR, SHALLOW_FRACTION, case_checks
    from campaign.model.paper import depth_scaling, t0_scaling

    sphere = SimpleNamespace(shape="sphere", mass=0.201, radius=0.0191, v_c=2.0, g_eff=9.81)
    bed = {"bulk_density": 1560.0}
    ratio = 0.201 / (4 / 3 * math.pi * 0.0191**3) / 1560.0
    d_pred, t0 = depth_scaling(2.0, 0.0191, ratio, 9.81), t0_scaling(0.0191, ratio, 9.81)
    good = {"impacted": True, "arrested": True, "d": 0.5 * d_pred, "t_c": 0.8 * t0, "final_depth": 0.5 * d_pred}
    assert case_checks(good, sphere, bed) == []
    names = lambda q, p=sphere: {c["name"] for c in case_checks({**good, **q}, p, bed)}  # noqa: E731
    assert names({"final_depth": -0.004, "rebound_speed": 0.5}) == {"rebound"}
    assert names({"d": 0.99 * SHALLOW_FRACTION * d_pred}) == {"shallow"}
    assert names({"t_c": 0.99 * t0 / COLLISION_FACTOR}) == names({"t_c": 1.01 * COLLISION_FACTOR * t0}) == {"collision-time"}
    disk = SimpleNamespace(**{**vars(sphere), "shape": "disk"})
    assert names({"t_c": 0.01 * t0, "d": 0.001}, disk) == set()
    assert names({"final_depth": -0.001}, disk) == {"rebound"}
