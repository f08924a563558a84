"""Size and roughness of sampled sliding surfaces after settling (the claim of the paper's
Fig. 5: S_3 is smoother than S_1 and S_2). Plain numpy, so drawing a figure loads no MuJoCo."""

from __future__ import annotations

import numpy as np

__all__ = ["surface_smoothness"]


def surface_smoothness(t: np.ndarray, S: np.ndarray, t0: float) -> dict[str, np.ndarray]:
    """RMS and total variation of surfaces (the layer surfaces S_i of eq. (7), or the s_i of
    eq. (3)) from ``t0`` to the end, per column of ``S`` (rows: samples at the times ``t``).

    Over the N rows k with t_k >= t0, trailing rows that are not finite dropped (a recording's
    end row, whose surfaces are NaN):

    * ``rms`` = sqrt((1/N) sum_k S[k]^2), the size (rows equally spaced in time);
    * ``tv`` = sum_{k<N} |S[k+1] - S[k]|, the total variation (it counts each chattering step,
      so it grows with the sampling rate: compare runs with the same control period);
    * ``tv_per_s`` = tv / (t_last - t_first), the total variation per second.

    Returns numpy arrays of shape ``S.shape[1:]`` (0-d for a 1-D ``S``), and ``t0``, ``t1``: the
    first and last time used. A NaN inside the window makes its column's values NaN.
    """
    t = np.asarray(t, dtype=float)
    S = np.asarray(S, dtype=float)
    if t.ndim != 1 or S.shape[:1] != t.shape:
        raise ValueError(f"t must be 1-D with one entry per row of S (t {t.shape}, S {S.shape})")
    finite = np.isfinite(S).reshape(S.shape[0], -1).all(axis=1)
    end = int(np.flatnonzero(finite)[-1]) + 1 if finite.any() else 0
    keep = np.flatnonzero(t[:end] >= t0)
    if keep.size < 2:
        raise ValueError(f"fewer than two finite rows from t0 = {t0}")
    w, tw = S[keep[0]:end], t[keep[0]:end]  # rows are in time order: one contiguous window
    tv = np.sum(np.abs(np.diff(w, axis=0)), axis=0)
    return {"rms": np.sqrt(np.mean(w ** 2, axis=0)), "tv": tv, "tv_per_s": tv / (tw[-1] - tw[0]),
            "t0": np.float64(tw[0]), "t1": np.float64(tw[-1])}
