"""Identification toolkit for multiloop manual control (seed paper Secs. III-IV, Appendix).

Works on recorded :class:`~identification.episode.Episode` objects, whoever flew them; imports
neither :mod:`mlid_env` nor :mod:`agents`. One module per concept:

* :mod:`~identification.recipe` -- the identification recipe (:class:`IdentificationSettings`),
  applied by :mod:`~identification.pipeline` (:func:`identify`: FC and ARX at the detected
  input frequencies, stable ARX structures pooled over runs) -- the validated entry point;
* :mod:`~identification.episode` -- recorded runs and their files, with
  :mod:`~identification.window` (the last whole forcing periods of a trial);
* :mod:`~identification.multisine` -- forcing-function definitions;
* :mod:`~identification.pilot_model` -- pilot-model parameters and analytic FRFs;
* :mod:`~identification.frf` -- the FRF estimate result object;
* :mod:`~identification.fourier` -- the Fourier-coefficient method (Sec. III), with
  :mod:`~identification.input_lines` (the input frequencies of a window),
  :mod:`~identification.fourier_interpolation` (Eq. 2's interpolation),
  :mod:`~identification.fourier_uncertainty` (SNR, bias and variance, Eqs. 4-11) and
  :mod:`~identification.fourier_errors` (its exceptions);
* :mod:`~identification.arx` -- MISO ARX and prediction-error models (Sec. IV);
* :mod:`~identification.fit` -- pilot-model parameter estimation, CRLB (Appendix);
* :mod:`~identification.metrics` -- RMSE, WMSE, SMV, coherence, VAF (Appendix);
* :mod:`~identification.margins` -- crossover frequency and phase margin (Sec. V.B.5);
* :mod:`~identification.plotting` -- Bode plots with confidence bands.
"""

from identification.arx import arx_identify, pem_identify
from identification.episode import SIGNALS, Episode, EpisodeFormatError
from identification.fit import (
    PilotModelFit,
    PilotModelFitBatch,
    fit_crossover_model,
    fit_pilot_model,
    fit_pilot_model_batch,
)
from identification.fourier import fc_identify
from identification.frf import FrequencyResponseEstimate
from identification.margins import crossover, crossover_of
from identification.metrics import coherence, frf_statistics
from identification.multisine import Multisine
from identification.pilot_model import (
    FIT_PARAMETER_NAMES,
    KC_DEFAULT,
    PilotModelParameters,
    hc_frf,
)
from identification.pipeline import Identification, cross_validation_vaf, identify
from identification.recipe import IdentificationSettings, load_recipe

__all__ = [
    "FIT_PARAMETER_NAMES",
    "KC_DEFAULT",
    "SIGNALS",
    "Episode",
    "EpisodeFormatError",
    "FrequencyResponseEstimate",
    "Identification",
    "IdentificationSettings",
    "Multisine",
    "PilotModelFit",
    "PilotModelFitBatch",
    "PilotModelParameters",
    "arx_identify",
    "coherence",
    "cross_validation_vaf",
    "crossover",
    "crossover_of",
    "fc_identify",
    "fit_crossover_model",
    "fit_pilot_model",
    "fit_pilot_model_batch",
    "frf_statistics",
    "hc_frf",
    "identify",
    "load_recipe",
    "pem_identify",
]
