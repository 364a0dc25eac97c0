"""Identification toolkit for multiloop manual control (seed paper Secs. III-IV, Appendix).

Works on recorded :class:`~identification.episode.Episode` objects, whoever flew them; imports
neither :mod:`mlid_env` nor :mod:`agents`.
"""

from identification.episode import SIGNALS, Episode, EpisodeFormatError
from identification.multisine import Multisine
from identification.pilot_model import (
    FIT_PARAMETER_NAMES,
    KC_DEFAULT,
    PilotModelParameters,
    hc_frf,
)

__all__ = [
    "FIT_PARAMETER_NAMES",
    "KC_DEFAULT",
    "SIGNALS",
    "Episode",
    "EpisodeFormatError",
    "Multisine",
    "PilotModelParameters",
    "hc_frf",
]
