r"""Repeated-measures analysis of variance of a condition effect across subjects.

Every subject flies every condition (a within-subject design), so the effect of a factor
(motion, task) on a fitted parameter is tested against the subjects' own variation of that
effect: the one-way repeated-measures ANOVA (e.g. Maxwell & Delaney, *Designing Experiments
and Analyzing Data*, 2nd ed., Ch. 11). With ``n`` subjects and ``k`` levels, ``y[i, j]`` the
parameter of subject ``i`` at level ``j``,

.. math::

    SS_A = n \sum_j (\bar y_{.j} - \bar y)^2, \quad
    SS_{err} = \sum_{ij} (y_{ij} - \bar y_{i.} - \bar y_{.j} + \bar y)^2, \quad
    F = \frac{SS_A / (k - 1)}{SS_{err} / ((k - 1)(n - 1))}.

For a factor of a crossed design with other factors (task x motion), ``y[i, j]`` is the
subject's mean over the other factors' levels; for a balanced design this gives exactly the
main-effect F of the factorial repeated-measures ANOVA (its error term is the factor x subject
interaction). With two levels ``F = t^2`` of the paired t-test.

Assumptions: the subjects are independent, the parameter is normally distributed across
subjects at each level (with 4 subjects this cannot be checked and the test leans on it), and
*sphericity* (equal variances of all level differences). Two levels satisfy sphericity
trivially; for more the Greenhouse-Geisser correction ``epsilon`` (Box's estimate) is applied
to both degrees of freedom. scipy suffices here (the design is balanced and complete), so
statsmodels is not a dependency; statsmodels' ``AnovaRM`` gives the same F for such data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from identification.errors import InputError

__all__ = ["RepeatedMeasuresResult", "rm_anova"]


@dataclass(frozen=True)
class RepeatedMeasuresResult:
    """One-way repeated-measures ANOVA of one parameter.

    Attributes
    ----------
    F : float
        The F statistic.
    df_effect, df_error : float
        Degrees of freedom (Greenhouse-Geisser corrected when ``k > 2``).
    p_value : float
        ``P(F' >= F)`` under the null hypothesis of no effect.
    epsilon : float
        Greenhouse-Geisser epsilon (1 for two levels).
    level_means : tuple of float
        Mean over subjects at each level.
    n_subjects : int
    """

    F: float
    df_effect: float
    df_error: float
    p_value: float
    epsilon: float
    level_means: tuple[float, ...]
    n_subjects: int


def rm_anova(y: ArrayLike) -> RepeatedMeasuresResult:
    """One-way repeated-measures ANOVA of ``y`` (subjects, levels) (see the module notes).

    Parameters
    ----------
    y : array_like, shape (n, k)
        One value per subject (rows) and level (columns), all finite; ``n >= 2``, ``k >= 2``.

    Returns
    -------
    RepeatedMeasuresResult

    Raises
    ------
    InputError
        For a shape other than (n >= 2, k >= 2) or non-finite values.
    """
    from scipy.stats import f as f_dist

    a = np.asarray(y, dtype=float)
    if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] < 2:
        raise InputError(f"rm_anova needs (subjects >= 2, levels >= 2) values; got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError("rm_anova needs finite values in every subject and level")
    n, k = a.shape
    grand = a.mean()
    ss_a = n * np.sum((a.mean(axis=0) - grand) ** 2)
    resid = a - a.mean(axis=1, keepdims=True) - a.mean(axis=0, keepdims=True) + grand
    ss_e = float(np.sum(resid**2))
    eps = 1.0 if k == 2 else _greenhouse_geisser(a)
    df1, df2 = eps * (k - 1), eps * (k - 1) * (n - 1)
    if ss_e <= 1e-300:
        F = np.inf if ss_a > 0 else np.nan
        p = 0.0 if ss_a > 0 else np.nan
    else:
        F = float((ss_a / (k - 1)) / (ss_e / ((k - 1) * (n - 1))))
        p = float(f_dist.sf(F, df1, df2))
    return RepeatedMeasuresResult(
        F=float(F),
        df_effect=float(df1),
        df_error=float(df2),
        p_value=p,
        epsilon=float(eps),
        level_means=tuple(float(v) for v in a.mean(axis=0)),
        n_subjects=n,
    )


def _greenhouse_geisser(a: np.ndarray) -> float:
    """Box's epsilon from the double-centred covariance of the levels."""
    k = a.shape[1]
    S = np.cov(a, rowvar=False)
    C = np.eye(k) - np.ones((k, k)) / k
    D = C @ S @ C
    tr = np.trace(D)
    tr2 = np.trace(D @ D)
    if tr2 <= 0:
        return 1.0
    return float(np.clip(tr**2 / ((k - 1) * tr2), 1.0 / (k - 1), 1.0))
