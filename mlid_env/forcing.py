"""The paper's forcing functions (Table 2) and their construction from a shaping filter.

The target ``ft`` and disturbance ``fd`` are 12-component multisines on the grid
``omega = k 2 pi / Tm`` with ``Tm = 81.92 s``. Their amplitudes follow the shaping filter

.. math:: H_f(s) = \\frac{(s + 10)^2}{(s + 1.25)^2} \\qquad \\text{Eq. (22)}

and the disturbance, which enters at the input of ``Hc = Kc / s^2``, is in addition
pre-filtered with the inverse plant ``1 / |Hc(j omega)| = omega^2 / Kc`` so that ``Hc fd`` has
the shape of ``Hf`` (Sec. V.A).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from identification.design import shaping_filter_gain  # Eq. (22), one formula
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT

__all__ = [
    "PAPER_DISTURBANCE",
    "PAPER_TARGET",
    "TM_PAPER",
    "random_phases",
    "shaped_multisine",
    "shaping_filter_gain",
]

#: Measurement time of the paper [s]; base frequency 2 pi / 81.92 = 0.0767 rad/s.
TM_PAPER = 81.92

# Table 2 of the seed paper, column by column: the disturbance's k1 and A1 [control unit],
# the target's k2 and A2 [rad].
_K1 = [5, 8, 11, 17, 28, 46, 59, 82, 106, 137, 178, 211]
_A1 = [0.0020, 0.0046, 0.0074, 0.0125, 0.0184, 0.0235,
       0.0264, 0.0316, 0.0382, 0.0489, 0.0669, 0.0848]  # fmt: skip
_K2 = [6, 9, 13, 19, 29, 47, 61, 83, 107, 139, 179, 213]
_A2 = [0.0568, 0.0495, 0.0397, 0.0278, 0.0162, 0.0078,
       0.0052, 0.0034, 0.0024, 0.0019, 0.0015, 0.0014]  # fmt: skip

#: Disturbance forcing function ``fd`` of Table 2 (k1, A1 [control unit]), zero phases.
PAPER_DISTURBANCE = Multisine(k=_K1, amplitude=_A1, period=TM_PAPER)

#: Target forcing function ``ft`` of Table 2 (k2, A2 [rad]), zero phases.
PAPER_TARGET = Multisine(k=_K2, amplitude=_A2, period=TM_PAPER)


def shaped_multisine(
    k: ArrayLike,
    gain: float,
    period: float = TM_PAPER,
    inverse_plant: bool = False,
    Kc: float = KC_DEFAULT,
    phase: ArrayLike | None = None,
) -> Multisine:
    """A multisine with amplitudes ``gain |Hf(j omega)|`` (Eq. 22).

    Parameters
    ----------
    k : array_like of int
        Integer frequency multiples of ``2 pi / period``.
    gain : float
        Scale of the amplitudes [signal unit]; Table 2's target is close to
        ``gain = 1.0e-3`` and its disturbance to ``gain = 9.3e-4`` with ``inverse_plant``.
    period : float
        Measurement time [s].
    inverse_plant : bool
        Multiply by ``1 / |Hc| = omega^2 / Kc``, as for a disturbance at the plant input.
    Kc : float
        Plant gain used by the inverse-plant prefilter [rad/s^2 per control unit].
    phase : array_like, optional
        Phases [rad]; zeros by default.
    """
    if not np.isfinite(gain) or gain < 0:
        raise ValueError(f"gain must be a non-negative finite number; got {gain}")
    ms = Multisine(k, np.ones(np.size(k)), phase, period)
    amp = gain * shaping_filter_gain(ms.omega)
    if inverse_plant:
        amp = amp * ms.omega**2 / Kc
    return Multisine(ms.k, amp, ms.phase, period)


def random_phases(ms: Multisine, rng: np.random.Generator) -> Multisine:
    """A copy of ``ms`` with phases drawn uniformly in [0, 2 pi) from ``rng``.

    Parameters
    ----------
    ms : Multisine
        The multisine whose frequencies and amplitudes are kept.
    rng : numpy.random.Generator
        Source of the phases [rad].
    """
    return ms.with_phase(rng.uniform(0.0, 2.0 * np.pi, size=len(ms)))
