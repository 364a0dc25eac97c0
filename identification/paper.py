"""Figures of the seed paper, in one place (Tables 1-4, the recommended ARX recipe).

Nothing in :mod:`identification` uses these as a silent default for a user's recording: a
caller asks for the paper's values by name (``recipe="paper"``, ``PAPER_TABLE3``). The task
(:mod:`mlid_env`) and the pilot model (:mod:`agents`) take their defaults from here.

This module sits in :mod:`identification`, the bottom of the import graph, because every layer
needs it: :mod:`mlid_env` for Table 2, :mod:`agents` for Table 1, :mod:`mlid` for Table 3.
It imports nothing from the project.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PAPER_MAX_INPUT_OMEGA",
    "PAPER_TABLE3",
    "RECOMMENDED_ORDERS",
    "RECOMMENDED_RATE",
]

#: Highest input frequency of Table 2 [rad/s] (target k = 213 on Tm = 81.92 s); the paper's
#: input band.
PAPER_MAX_INPUT_OMEGA = 213 * 2 * np.pi / 81.92

#: Sample rate [Hz] recommended for the paper's data: Nyquist 31.4 rad/s, about twice the
#: highest input frequency (16.3 rad/s) and well above the neuromuscular mode (12 rad/s).
#: At the recorded 100 Hz the ARX noise model ``1/A`` spends its freedom on the remnant's
#: high-frequency part (Sec. IV.D); with the orders FPE picks there, (8, 8, 8, 40, 37),
#: 1,000 Monte Carlo runs at r = 0.1 show a bias of ``|H|`` of up to 8 standard deviations,
#: analytic standard deviations up to 14 % (``Hpe``) and 18 % (``Hpx``) off the sample
#: values and an RMSE
#: 2-2.5 times that at 10 Hz.
RECOMMENDED_RATE = 10.0

#: ``(na, nb_e, nb_x, nk_e, nk_x)`` recommended at :data:`RECOMMENDED_RATE` for the paper's
#: condition (Table 1 pilot, r = 0.1). Delays 0.3 s and 0.2 s (Table 1: 0.32 s, 0.29 s; the
#: eight ``B`` coefficients interpolate the fractional rest). With 10,000 Monte Carlo runs
#: the mean analytic standard deviations of ``|Hpe|`` and ``|Hpx|`` (Eq. 16) are within
#: 0.955-1.004 and 0.984-1.060 of the sample values at the 24 input frequencies, the bias of
#: ``|H|`` within 0.66 standard deviations, and the noise-free FRF error 0.22 %.
RECOMMENDED_ORDERS: tuple[int, int, int, int, int] = (8, 8, 8, 3, 2)


PAPER_TABLE3 = {
    "Kv": (8.98e-2, 5.84e-2),
    "tau_vl": (2.44, 1.05),
    "tau_v": (1.38e-2, 8.44e-3),
    "Km": (2.71e-1, 9.64e-2),
    "tau_m": (1.38e-2, 8.31e-3),
    "zeta_nm": (5.87e-2, 2.76e-2),
    "omega_nm": (6.56e-1, 4.62e-1),
}
"""Table 3 of the seed paper: mean absolute error of the fitted parameters (FC, ARX)."""
