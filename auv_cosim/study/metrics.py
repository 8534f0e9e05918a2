"""Performance metrics of a co-simulation result (numpy arrays on a time grid).

All metrics take the sampled signals as the master records them (one row per
communication point). Definitions, used throughout the report:

- tracking error e_x = y - y_r; RMS and IAE = int |e_x| dt (trapezoidal rule)
  over t >= t_transient, and max |e_x| over the same span;
- settling time after a reference step at t_s from level y0 to y1: the time from
  t_s until y stays inside y1 +- band |y1 - y0| (band = 2 % unless stated) up to the
  next step (or the end of the run); NaN if it never stays inside;
- control effort: RMS u and max |u|;
- chattering, two numbers that tell the amplitude and the rate of switching apart:
  * high-frequency RMS: RMS of u minus its centred moving average over a window
    of 2m + 1 samples, m = round(window / (2 h)) (window = 50 ms unless stated),
    evaluated where the whole window lies inside the record;
  * sign changes of du per second: du_k = u_{k+1} - u_k, steps with
    |du_k| <= tolerance dropped (tolerance = 1e-9 (1 + max |u|), rounding noise),
    then the number of sign changes of the remaining sequence divided by the span;
  * total variation of u per second, sum |du_k| / span;
- estimation error: RMS(e - e_hat);
- fin limit: max |u| > limit (0.349 rad, 20 deg) and the fraction of time |u| > limit;
- benchmark: max over the states of |x_i| over the last quarter of the run.
"""
import math

import numpy as np

from auv_cosim.vehicle import nps_auv2

FIN_LIMIT = nps_auv2.FIN_LIMIT  # rad, +-20 deg fin limit of the NPS AUV II
CHATTER_WINDOW = 0.05  # s, moving-average window of the high-frequency RMS
SETTLING_BAND = 0.02  # fraction of the step size


def _span(t, start=None, stop=None):
    t = np.asarray(t, dtype=float)
    mask = np.ones(t.shape, dtype=bool)
    if start is not None:
        mask &= t >= start
    if stop is not None:
        mask &= t <= stop
    if not mask.any():
        raise ValueError(f"no samples between t = {start} and t = {stop} (record spans {t[0]}..{t[-1]} s)")
    return mask


def rms(x):
    """Root mean square of the samples."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def iae(t, e):
    """Integral of |e| dt by the trapezoidal rule."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(e, dtype=float))
    return float(np.sum(0.5 * (a[1:] + a[:-1]) * np.diff(t)))


def max_abs(x):
    return float(np.max(np.abs(np.asarray(x, dtype=float))))


def tracking(t, y, y_ref, t_transient=0.0):
    """RMS, IAE and max |y - y_r| over t >= t_transient."""
    mask = _span(t, t_transient)
    error = np.asarray(y, dtype=float)[mask] - np.asarray(y_ref, dtype=float)[mask]
    return {"rms": rms(error), "iae": iae(np.asarray(t)[mask], error), "max": max_abs(error)}


def settling_time(t, y, step_time, level_before, level_after, band=SETTLING_BAND, until=None):
    """Time after step_time from which y stays within level_after +- band |step| up to ``until``."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    step = level_after - level_before
    if step == 0.0:
        raise ValueError("a step from a level to the same level has no settling time")
    mask = _span(t, step_time, until)
    ts, ys = t[mask], y[mask]
    outside = np.abs(ys - level_after) > band * abs(step)
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == len(ts) - 1:
        return math.nan
    return float(ts[last + 1] - step_time)


def moving_average_residual(u, h, window=CHATTER_WINDOW):
    """u minus its centred moving average over 2m + 1 samples, m = round(window / 2h)."""
    u = np.asarray(u, dtype=float)
    m = int(round(window / (2.0 * h)))
    if m < 1:
        raise ValueError(f"window {window} s is shorter than two steps of h = {h} s")
    n = 2 * m + 1
    if len(u) < n:
        raise ValueError(f"{len(u)} samples are fewer than the {n} of the moving-average window")
    cumulative = np.concatenate(([0.0], np.cumsum(u)))
    average = (cumulative[n:] - cumulative[:-n]) / n
    return u[m:len(u) - m] - average


def chattering_rms(u, h, window=CHATTER_WINDOW):
    """RMS of u minus its centred moving average (high-frequency content of u)."""
    return rms(moving_average_residual(u, h, window))


def du_sign_change_rate(t, u, tolerance=None):
    """Sign changes of du per second; steps with |du| <= tolerance are dropped."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    du = np.diff(u)
    if tolerance is None:
        tolerance = 1e-9 * (1.0 + max_abs(u))
    significant = du[np.abs(du) > tolerance]
    changes = np.count_nonzero(np.signbit(significant[1:]) != np.signbit(significant[:-1]))
    return float(changes / (t[-1] - t[0]))


def total_variation_rate(t, u):
    """sum |du| per second."""
    t = np.asarray(t, dtype=float)
    return float(np.sum(np.abs(np.diff(np.asarray(u, dtype=float)))) / (t[-1] - t[0]))


def control(t, u, h, t_transient=0.0, window=CHATTER_WINDOW, limit=FIN_LIMIT):
    """Effort, chattering and fin-limit metrics of u over t >= t_transient."""
    mask = _span(t, t_transient)
    ts = np.asarray(t, dtype=float)[mask]
    us = np.asarray(u, dtype=float)[mask]
    over = np.abs(us) > limit
    return {
        "u_rms": rms(us),
        "u_max": max_abs(us),
        "chatter_rms": chattering_rms(us, h, window),
        "du_sign_changes_per_s": du_sign_change_rate(ts, us),
        "u_variation_per_s": total_variation_rate(ts, us),
        "over_limit": bool(over.any()),
        "time_over_limit": float(np.mean(over)),
    }


def estimation_error_rms(t, e, e_hat, t_transient=0.0):
    mask = _span(t, t_transient)
    return rms(np.asarray(e, dtype=float)[mask] - np.asarray(e_hat, dtype=float)[mask])


def last_quarter_max(t, *states):
    """max_i max |x_i| over the last quarter of the run, t >= t0 + 3/4 (t_end - t0)."""
    t = np.asarray(t, dtype=float)
    mask = _span(t, t[0] + 0.75 * (t[-1] - t[0]))
    return max(max_abs(np.asarray(x)[mask]) for x in states)
