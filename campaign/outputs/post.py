"""From the impactor's history to the paper's derived quantities (pure numpy).

Conventions (as in Goldman & Umbanhowar 2008): z is up; the acceleration
a = dv_z/dt is positive while the grains decelerate the falling impactor; depth
is measured from the initial free surface down to the impactor's lowest point.

The history written by the impact deck has, every output interval Delta:
t, z_low (lowest point), v_z (both at t) and F_z, the grains' contact force on
the impactor averaged over (t - Delta, t].  The acceleration is the finite
difference a = (v_k - v_{k-1}) / Delta, placed at the interval's middle; it
agrees with F_z/m - g up to the velocity-Verlet half steps at the interval ends.

Definitions:

* impact instant t_i: first contact, the first interval whose mean contact force
  exceeds ``CONTACT_FORCE`` m g (t_i is the sample before it, within one output
  interval of the contact); v_c is -v_z there.  (Coarse grains
  stand proud of the mean free surface, so a light, slow sphere can stop before its
  lowest point crosses it: its d is then small or negative, as measured.)
* arrest t_a: the first time after t_i that the impactor's downward speed falls to
  ``arrest_speed(v_c)`` = min(``ARREST_SPEED``, ``ARREST_FRACTION`` v_c) (5 mm/s, or 1 % of v_c for
  slow impacts), the paper's "the object comes to rest, v = 0" read at the resolution of a
  speed integrated from its accelerometer; t_c = t_a - t_i; d = depth at t_a.  A sphere reaches
  rest through the a_stop plateau (~10 m/s^2), so the threshold moves its t_a by ~0.5 ms
  from the zero crossing; a disk can creep on at ~1 mm/s for tens of ms after it has
  stopped (its slowly yielding bed), which is rest, not collision;
* a(t) is smoothed over ``SMOOTH_WINDOW`` (1 ms, the 1 kHz bandwidth of the
  paper's ADXL150 accelerometer) before peaks are read;
* a_peak: the maximum of smoothed a between t_i and t_a;
* the overshoot after arrest (see ``overshoot``): its depth and duration, the rebound;
* a_stop: the size of the drop of a as the impactor comes to rest, i.e. the
  plateau of a just before arrest: the median of smoothed a while
  -min(0.25 m/s, 0.3 v_c) < v_z < 0 (the paper: "at very low velocities
  (v < 0.25 m/s) a becomes constant - this is the regime of a_stop").
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ReadError

SMOOTH_WINDOW = 1e-3  # s
CONTACT_FORCE = 0.05  # first contact: mean contact force above this fraction of m g
STOP_WINDOW_SPEED = 0.25  # m/s
ARREST_SPEED = 5e-3  # m/s: below this downward speed the impactor is at rest ...
ARREST_FRACTION = 0.01  # ... or below this fraction of v_c, whichever is smaller
HISTORY_COLUMNS = ("t", "z_low", "v_z", "F_z", "ke_grains", "dt_over_rayleigh", "dt_over_hertz", "overlap_max")


def read_history(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ReadError(path, f"cannot read history: {exc}") from None
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if len(rows) < 3:
        raise ReadError(path, f"history has {len(rows)} rows; at least 3 needed")
    try:
        data = np.array([[float(v) for v in ln.split()] for ln in rows])
    except ValueError as exc:
        raise ReadError(path, f"non-numeric history row: {exc}") from None
    if data.ndim != 2 or data.shape[1] != len(HISTORY_COLUMNS):
        raise ReadError(path, f"expected {len(HISTORY_COLUMNS)} columns {HISTORY_COLUMNS}")
    if not np.all(np.isfinite(data)):
        raise ReadError(path, "history contains NaN or infinite values")
    return {c: data[:, k] for k, c in enumerate(HISTORY_COLUMNS)}


def smooth(y: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over n samples (edges use the samples available; a series shorter than n is averaged
    over all it has, the result as long as the series)."""
    n = min(n, len(y))
    if n <= 1:
        return y.copy()
    kernel = np.ones(n)
    num = np.convolve(y, kernel, mode="same")
    den = np.convolve(np.ones_like(y), kernel, mode="same")
    return num / den


def _crossing(t, y, level, start, rising):
    """First interpolated time at index >= start where y crosses ``level``."""
    y = y - level
    for k in range(max(start, 1), len(y)):
        a, b = y[k - 1], y[k]
        if (rising and a < 0 <= b) or (not rising and a > 0 >= b):
            frac = 0.0 if a == b else a / (a - b)
            return t[k - 1] + frac * (t[k] - t[k - 1]), k
    return math.nan, None


def arrest_speed(v_c: float) -> float:
    """The downward speed below which an impactor that hit at v_c counts as arrested (t_a, t_c, d): a measurement
    of the history, not the deck's ``rest_speed`` (when LIGGGHTS may stop, well after the arrest)."""
    return min(ARREST_SPEED, ARREST_FRACTION * abs(v_c))


def kinematics(hist: dict, mass: float, g: float, z_surface: float) -> dict[str, np.ndarray]:
    """Series: t, depth, v, and a (with its time base t_a at interval midpoints)."""
    t, z, v, F = hist["t"], hist["z_low"], hist["v_z"], hist["F_z"]
    dt_out = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    t_mid = t - 0.5 * dt_out
    a = np.empty_like(v)
    a[1:] = np.diff(v) / np.diff(t)
    a[0] = F[0] / mass - g
    return {"t": t, "depth": z_surface - z, "v": v, "a": a, "t_a": t_mid, "F": F}


def derive(hist: dict, mass: float, g: float, z_surface: float, radius: float) -> dict:
    """The derived quantities of one impact, with diagnostics; NaN where undefined."""
    k = kinematics(hist, mass, g, z_surface)
    t, depth, v, a, t_mid = k["t"], k["depth"], k["v"], k["a"], k["t_a"]
    dt_out = float(np.median(np.diff(t)))
    a_s = smooth(a, max(1, int(round(SMOOTH_WINDOW / dt_out))))
    out = {"arrested": False, "impacted": False}

    touching = np.nonzero(hist["F_z"] > CONTACT_FORCE * mass * g)[0]
    touching = touching[touching >= 1]
    i0 = int(touching[0]) if len(touching) else None
    if i0 is not None:
        t_i = t[i0 - 1]  # the last sample before contact: v there is the impact speed
    if i0 is None:
        return {**out, "d": math.nan, "t_c": math.nan, "a_peak": math.nan, "a_stop": math.nan,
                "overshoot_depth": math.nan, "overshoot_duration": math.nan, "rebound_speed": math.nan,
                "rebound_height": math.nan, "overshoot_window": math.nan,
                "v_c_measured": math.nan, "t_impact": math.nan, "t_arrest": math.nan, "t_peak": math.nan,
                "max_depth": float(depth.max()), "final_depth": float(depth[-1])}
    out["impacted"] = True
    v_c = -float(np.interp(t_i, t, v))
    t_a, ia = _crossing(t, v, -arrest_speed(v_c), i0, rising=True)
    if ia is None:
        ia = len(t) - 1
        d = float(depth[i0:].max())
    else:
        out["arrested"] = True
        d = float(np.interp(t_a, t, depth))
    window = (t_mid >= t_i) & (t_mid <= (t_a if out["arrested"] else t[-1]))
    if window.any():
        kpk = int(np.argmax(np.where(window, a_s, -np.inf)))
        a_peak, t_peak = float(a_s[kpk]), float(t_mid[kpk] - t_i)
    else:
        a_peak = t_peak = math.nan
    a_stop = math.nan
    if out["arrested"]:
        vw = min(STOP_WINDOW_SPEED, 0.3 * v_c)
        # velocity at the midpoints, to match a's time base
        v_mid = np.interp(t_mid, t, v)
        sel = (t_mid >= t_i) & (t_mid <= t_a) & (v_mid > -vw) & (v_mid < 0)
        if sel.sum() >= 2:
            a_stop = float(np.median(a_s[sel]))
    out.update(overshoot(t, depth, v, t_mid, a_s, t_a if out["arrested"] else math.nan,
                         float(t_a - t_i) if out["arrested"] else math.nan))
    out.update({
        "d": d, "t_c": float(t_a - t_i) if out["arrested"] else math.nan,
        "a_peak": a_peak, "t_peak": t_peak, "a_stop": a_stop,
        "v_c_measured": v_c, "t_impact": float(t_i), "t_arrest": float(t_a) if out["arrested"] else math.nan,
        "max_depth": float(depth.max()), "final_depth": float(depth[-1]),
        "d_over_R": d / radius,
    })
    return out


def overshoot(t, depth, v, t_mid, a_s, t_a: float, t_c: float) -> dict:
    """The end of the collision (the paper's Fig. 14): after arrest, the acceleration overshoots below
    zero and the impactor moves back up.  Over a window of max(0.5 t_c, 10 ms) after arrest (what the
    history holds of it): the overshoot's depth (-min a, m/s^2), its duration (the first stretch of
    a < 0), the peak upward speed and the rebound height (the rise of the lowest point)."""
    nan = {"overshoot_depth": math.nan, "overshoot_duration": math.nan, "rebound_speed": math.nan,
           "rebound_height": math.nan, "overshoot_window": math.nan}
    if not math.isfinite(t_a):
        return nan
    w_end = min(float(t[-1]), t_a + max(0.5 * t_c, 0.010))
    win = (t_mid > t_a) & (t_mid <= w_end)
    pos = (t > t_a) & (t <= w_end)
    if win.sum() < 3 or pos.sum() < 2:
        return nan
    a_w, t_w = a_s[win], t_mid[win]
    neg = np.nonzero(a_w < 0)[0]
    if len(neg):
        start = neg[0]
        stop = start
        while stop + 1 < len(a_w) and a_w[stop + 1] < 0:
            stop += 1
        duration = float(t_w[stop] - t_w[start]) + float(np.median(np.diff(t_w))) if len(t_w) > 1 else 0.0
    else:
        duration = 0.0
    d_a = float(np.interp(t_a, t, depth))
    return {"overshoot_depth": float(max(0.0, -a_w.min())), "overshoot_duration": duration,
            "rebound_speed": float(max(0.0, v[pos].max())), "rebound_height": float(max(0.0, d_a - depth[pos].min())),
            "overshoot_window": float(w_end - t_a)}
