"""Exceptions of the Fourier-coefficient method (seed paper Sec. III).

Two families, both :class:`~identification.errors.InputError` (hence ``ValueError``):

* :class:`~identification.checks.SignalError` -- a signal or sample time nothing can be
  identified from (not numeric, NaN, constant, mismatched shapes, bad ``dt``). It is the one
  signal error of the whole toolkit: the FC method, ARX, the metrics and the episode reader
  raise it with the same wording.
* :class:`FourierIdentificationError` and its subclasses -- what only the FC method refuses:
  forcing frequencies it cannot find or use, a window with leakage, sampling too slow for the
  input frequencies, singular equations, settings out of range.
"""

from __future__ import annotations

from identification.checks import SignalError
from identification.errors import InputError

__all__ = [
    "ForcingFrequencyError",
    "FourierIdentificationError",
    "LeakageError",
    "SamplingError",
    "SignalError",
    "SingularEquationsError",
]


class FourierIdentificationError(InputError):
    """Input or settings the Fourier-coefficient method cannot identify with."""


class ForcingFrequencyError(FourierIdentificationError):
    """No usable forcing frequencies: none detected, target and disturbance overlapping, or
    given bins that the recorded forcing functions do not excite."""


class LeakageError(FourierIdentificationError):
    """The window is not an integer number of forcing-function periods (spectral leakage)."""


class SamplingError(FourierIdentificationError):
    """The sampling is too slow for the highest input frequency (Nyquist, Sec. III.D)."""


class SingularEquationsError(FourierIdentificationError):
    """The 2x2 FC equations of Eq. (2) are singular (determinant of Eq. 3 near zero)."""
