"""Run metrics: windows of max |e|, RMS error, settling time, final estimates."""

from __future__ import annotations

import numpy as np


def window_max(t: np.ndarray, e: np.ndarray, t0: float, t1: float) -> float:
    """``max |e|`` over ``t0 <= t <= t1`` (NaN for an empty window)."""
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    return float(np.max(np.abs(e[sel]))) if np.any(sel) else float("nan")


def settling_time(t: np.ndarray, e: np.ndarray, tol: float) -> float:
    """First time after which ``|e|`` stays below ``tol`` (NaN if never)."""
    above = np.flatnonzero(np.abs(e) >= tol)
    if above.size == 0:
        return float(t[0])
    if above[-1] == e.size - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def settling_text(t: float) -> str:
    """A settling time for people: ``12.34 s``, or ``not within the run`` (the metric's NaN)."""
    return "not within the run" if t != t else f"{t:.2f} s"


def tracking_metrics(t: np.ndarray, e: np.ndarray, window: float = 10.0) -> dict:
    """Metrics of a tracking-error trajectory ``e(t) = y(t) - y_m(t)``.

    Returns max |e| overall, over the first and the last ``window`` seconds
    and over consecutive windows, RMS e, and settling times to 1e-3 and 1e-4.
    """
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    if t.size == 0:                 # no sample (a formation member lost before its first): every metric undefined
        nan = float("nan")
        return {"max_abs_e": nan, "max_abs_e_first_window": nan, "max_abs_e_last_window": nan, "window_s": window,
                "max_abs_e_windows": [], "rms_e": nan, "settling_time_1e-3": nan, "settling_time_1e-4": nan}
    T0, T1 = float(t[0]), float(t[-1])
    edges = np.arange(T0, T1, window)
    return {
        "max_abs_e": float(np.max(np.abs(e))),
        "max_abs_e_first_window": window_max(t, e, T0, T0 + window),
        "max_abs_e_last_window": window_max(t, e, T1 - window, T1),
        "window_s": window,
        "max_abs_e_windows": [[float(a), window_max(t, e, a, min(a + window, T1))] for a in edges],
        "rms_e": float(np.sqrt(np.mean(e**2))),
        "settling_time_1e-3": settling_time(t, e, 1e-3),
        "settling_time_1e-4": settling_time(t, e, 1e-4),
    }


def formation_metrics(t: np.ndarray, e: dict[str, np.ndarray], tracks: dict[str, str], window: float = 10.0) -> dict:
    """Per-follower metrics of a formation and the string amplification along its chains.

    Parameters
    ----------
    t : (N,) s
        Sample times, shared by every follower.
    e : dict
        ``{name: (N,) rad}``, each follower's ``y_i - y_ref`` (``y_ref`` the output of whom it tracks).
    tracks : dict
        ``{name: "leader" or a follower's name}``, in the order to report.

    Returns
    -------
    dict
        ``{name: {"tracks", max |e| overall, first and last windows, RMS, settling times}}``; a
        follower behind another also has ``l2_ratio_to_tracked = ||e_i||_2 / ||e_j||_2`` and
        ``peak_ratio_to_tracked`` (max |e_i| over max |e_j|), ``j`` whom it tracks.
    """
    out = {}
    for name, whom in tracks.items():
        ei = np.asarray(e[name], float)
        ok = np.isfinite(ei)        # NaN where the follower (or whom it tracks) has no sample
        met = tracking_metrics(t[ok], ei[ok], window)
        out[name] = {"tracks": whom, "samples_compared": int(np.count_nonzero(ok)),
                     **{k: v for k, v in met.items() if k != "max_abs_e_windows"}}
        both = ok & np.isfinite(np.asarray(e[whom], float)) if whom != "leader" else ok
        if whom != "leader" and np.any(both):
            ej = np.asarray(e[whom], float)
            ei, ej = ei[both], ej[both]
            out[name]["l2_ratio_to_tracked"] = float(np.linalg.norm(ei) / max(float(np.linalg.norm(ej)), 1e-300))
            out[name]["peak_ratio_to_tracked"] = float(np.max(np.abs(ei)) / max(float(np.max(np.abs(ej))), 1e-300))
    return out
