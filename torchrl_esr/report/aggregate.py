"""Aggregate scores over seeds and tasks with rliable: IQM, mean and bootstrap CIs.

The interquartile mean (IQM) is rliable's ``aggregate_iqm``: ``scipy.stats.trim_mean`` with
``proportiontocut=0.25`` over all ``seeds x tasks`` values pooled. :func:`_interquartile_mean`
computes it with the same ``np.partition`` and mean as scipy, so the numbers are bit-identical,
without the per-call overhead of scipy's array-API dispatch, which the bootstrap pays once per
replication and which was most of a sweep report's time. Confidence intervals are
rliable's stratified bootstrap (``library.get_interval_estimates``, percentile method):
seeds are resampled with replacement within each task.

Few seeds (fewer than 4). ``trim_mean`` cuts ``floor(0.25 * N)`` values from each end of the
``N = seeds x tasks`` pooled values, so with ``N < 4`` nothing is cut and the IQM is the
mean; with one seed every bootstrap resample is the same run, so the interval collapses to
the point. The numbers are still computed (they are what the data says) and the result
carries a ``note`` saying so, which tables print as a footnote.

Reproducibility. rliable 1.2's ``StratifiedBootstrap.update_indices`` draws from numpy's
global generator and ignores its ``random_state`` argument; :func:`_seeded_numpy_global_rng`
is the one place that works around it, seeding the global generator for the duration of the
bootstrap and restoring its previous state afterwards.

rliable (and scipy, through it) is imported by :func:`_rliable` when an aggregate is first
computed: it is the optional ``report`` extra and takes over a second to import, and plotting
one run's learning curve needs neither.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "Aggregate",
    "CurveAggregate",
    "aggregate",
    "aggregate_curves",
    "few_seeds_note",
]

DEFAULT_REPS = 2000
DEFAULT_CONFIDENCE = 0.95
MIN_SEEDS_FOR_IQM = 4


@dataclass(frozen=True)
class Aggregate:
    """Aggregate of one algorithm's ``[seeds, tasks]`` scores.

    Attributes:
        iqm: interquartile mean over all seeds and tasks.
        iqm_ci: ``(low, high)`` stratified-bootstrap confidence interval of the IQM.
        mean: mean over tasks of the per-task mean over seeds.
        mean_ci: ``(low, high)`` confidence interval of the mean.
        seeds: number of seeds (runs per task).
        tasks: number of tasks.
        confidence: coverage of the intervals, e.g. 0.95.
        note: why the numbers need care (fewer than 4 seeds), or None.
    """

    iqm: float
    iqm_ci: tuple[float, float]
    mean: float
    mean_ci: tuple[float, float]
    seeds: int
    tasks: int
    confidence: float
    note: str | None = None

    def as_dict(self) -> dict:
        """A JSON-serialisable dict of the fields (intervals as two-element lists)."""
        out = asdict(self)
        out["iqm_ci"] = list(self.iqm_ci)
        out["mean_ci"] = list(self.mean_ci)
        return out


@dataclass(frozen=True)
class CurveAggregate:
    """IQM learning curve of one algorithm: ``iqm [steps]`` and ``ci [2, steps]`` (low, high)."""

    iqm: np.ndarray
    ci: np.ndarray
    seeds: int
    tasks: int
    confidence: float
    note: str | None = None


def few_seeds_note(seeds: int, tasks: int) -> str | None:
    """The caveat for ``seeds < 4`` (see the module docstring), or None when there is none."""
    if seeds >= MIN_SEEDS_FOR_IQM:
        return None
    pooled = seeds * tasks
    trimmed = pooled // 4
    if seeds == 1:
        spread = "one seed: the interval equals the point and says nothing about seed variance"
    else:
        spread = f"{seeds} seeds: the bootstrap interval understates the uncertainty"
    values = f"{pooled} value" + ("" if pooled == 1 else "s")
    if trimmed == 0:
        iqm = f"IQM of {values} trims nothing and equals the mean"
    else:
        iqm = f"IQM of {values} trims {trimmed} from each end"
    return f"{iqm}; {spread}"


def _rliable():
    """rliable's ``(library, metrics)`` modules, or an ImportError that says how to get them."""
    try:
        from rliable import library, metrics
    except ImportError as err:
        raise ImportError(
            "aggregating scores needs rliable (and pandas < 3 for its dependency arch): "
            "pip install 'torchrl_esr[report]'"
        ) from err
    return library, metrics


@contextlib.contextmanager
def _seeded_numpy_global_rng(seed: int) -> Iterator[None]:
    """Seed numpy's global generator inside the block, then restore its previous state.

    Workaround: rliable 1.2's ``StratifiedBootstrap`` draws its resampling indices with
    ``np.random.choice`` and ignores the ``random_state`` it is given.
    """
    previous = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(previous)


def _check_scores(name: str, scores: np.ndarray, ndim: int, layout: str) -> np.ndarray:
    """Return ``scores`` as a float64 array after checking its shape and values."""
    array = np.asarray(scores, dtype=np.float64)
    if array.ndim != ndim:
        hint = " (for one task use scores[:, None])" if ndim == 2 and array.ndim == 1 else ""
        raise ValueError(f"scores of '{name}' have shape {array.shape}; expected {layout}{hint}")
    if 0 in array.shape:
        raise ValueError(f"scores of '{name}' are empty (shape {array.shape}); expected {layout}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"scores of '{name}' contain NaN or inf; drop the failed runs before aggregating")
    return array


def _check_confidence(confidence: float, reps: int) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), e.g. 0.95; got {confidence}")
    if reps < 1:
        raise ValueError(f"reps (bootstrap replications) must be >= 1; got {reps}")


def _interquartile_mean(values: np.ndarray, axis: int) -> np.ndarray:
    """``scipy.stats.trim_mean(values, 0.25, axis)`` for a numpy array, bit for bit.

    The same steps as scipy's: partition at the two cut points, then the mean of the middle
    slice (``floor(N / 4)`` values cut from each end of the ``N`` along ``axis``).
    """
    values = np.asarray(values, dtype=np.result_type(values, np.float64))
    count = values.shape[axis]
    cut = int(0.25 * count)
    middle = [slice(None)] * values.ndim
    middle[axis] = slice(cut, count - cut)
    return np.partition(values, (cut, count - cut - 1), axis)[tuple(middle)].mean(axis)


def _iqm_and_mean(scores: np.ndarray) -> np.ndarray:
    """``[iqm, mean]`` of ``[seeds, tasks]`` scores (rliable's ``aggregate_iqm`` and ``aggregate_mean``)."""
    _, metrics = _rliable()
    return np.array([_interquartile_mean(scores.ravel(), axis=0), metrics.aggregate_mean(scores)])


def aggregate(
    scores: Mapping[str, np.ndarray],
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> dict[str, Aggregate]:
    """IQM and mean with stratified-bootstrap confidence intervals, per algorithm.

    Args:
        scores: ``{algo: array [seeds, tasks]}`` of final scores (one value per run and task).
            Algorithms may have different numbers of seeds.
        reps: bootstrap replications (rliable's default is 50000; this default of 2000 keeps
            reports fast on a CPU; a few hundred are enough for tests).
        confidence: coverage of the intervals.
        seed: seed of the bootstrap, so the same scores give the same intervals.

    Returns:
        ``{algo: Aggregate}`` in the order of ``scores``.
    """
    _check_confidence(confidence, reps)
    checked = {algo: _check_scores(algo, s, 2, "[seeds, tasks]") for algo, s in scores.items()}
    library, _ = _rliable()
    with _seeded_numpy_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            checked, _iqm_and_mean, reps=reps, confidence_interval_size=confidence
        )
    out = {}
    for algo, array in checked.items():
        (iqm, mean), ci = points[algo], intervals[algo]  # ci: [2 (low, high), 2 (iqm, mean)]
        seeds, tasks = array.shape
        out[algo] = Aggregate(
            iqm=float(iqm),
            iqm_ci=(float(ci[0, 0]), float(ci[1, 0])),
            mean=float(mean),
            mean_ci=(float(ci[0, 1]), float(ci[1, 1])),
            seeds=seeds,
            tasks=tasks,
            confidence=confidence,
            note=few_seeds_note(seeds, tasks),
        )
    return out


def _iqm_per_step(curves: np.ndarray) -> np.ndarray:
    """IQM at every step of ``[seeds, tasks, steps]`` curves, vectorised over steps.

    Equal to ``metrics.aggregate_iqm(curves[..., t])`` for each ``t`` (same trimmed mean of the
    pooled seeds x tasks values), in one call instead of one per step.
    """
    pooled = curves.reshape(-1, curves.shape[-1])  # [seeds * tasks, steps]
    return _interquartile_mean(pooled, axis=0)  # [steps]


def aggregate_curves(
    curves: Mapping[str, np.ndarray],
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> dict[str, CurveAggregate]:
    """IQM at every evaluation step with stratified-bootstrap confidence intervals.

    Args:
        curves: ``{algo: array [seeds, tasks, steps]}``, every run evaluated at the same steps.
        reps, confidence, seed: as in :func:`aggregate`.

    Returns:
        ``{algo: CurveAggregate}`` with ``iqm [steps]`` and ``ci [2, steps]``.
    """
    _check_confidence(confidence, reps)
    checked = {algo: _check_scores(algo, c, 3, "[seeds, tasks, steps]") for algo, c in curves.items()}
    library, _ = _rliable()
    with _seeded_numpy_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            checked, _iqm_per_step, reps=reps, confidence_interval_size=confidence
        )
    out = {}
    for algo, array in checked.items():
        seeds, tasks, _ = array.shape
        out[algo] = CurveAggregate(
            iqm=np.asarray(points[algo]),  # [steps]
            ci=np.asarray(intervals[algo]),  # [2, steps]
            seeds=seeds,
            tasks=tasks,
            confidence=confidence,
            note=few_seeds_note(seeds, tasks),
        )
    return out
