"""Aggregate scores over runs the way the field reports them: the interquartile mean (IQM) with
a 95 % stratified bootstrap confidence interval, computed by rliable (an optional extra,
requirements/extras.in). Without rliable the intervals are None and the caller says so."""

from __future__ import annotations

import warnings

import numpy as np

REPS = 2000  # bootstrap resamples
CONFIDENCE = 0.95


def rliable_available() -> bool:
    try:
        import rliable  # noqa: F401
    except ImportError:
        return False
    return True


def iqm_with_ci(scores: dict[str, np.ndarray], seed: int = 0
                ) -> dict[str, tuple[float, float, float]] | None:
    """Per name: (IQM, CI low, CI high) of its scores, an array of runs x tasks (runs resampled
    within each task: the stratified bootstrap); None without rliable."""
    if not rliable_available():
        return None
    from rliable import library as rly
    from rliable import metrics

    def iqm(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x)])

    arrays = {name: np.asarray(v, float).reshape(len(v), -1) for name, v in scores.items()}
    with warnings.catch_warnings():  # arch's note that rliable passes a RandomState
        warnings.simplefilter("ignore", FutureWarning)
        points, intervals = rly.get_interval_estimates(
            arrays, iqm, reps=REPS, confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(seed))
    return {name: (float(points[name][0]), float(intervals[name][0, 0]),
                   float(intervals[name][1, 0])) for name in arrays}
