"""Bode plots: what is drawn, and that drawing leaves matplotlib's global state alone."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.testing import assert_allclose

from identification import PilotModelParameters
from identification.frf import FrequencyResponseEstimate
from identification.plotting import bode_plot


def _estimates() -> list[FrequencyResponseEstimate]:
    p = PilotModelParameters()
    sparse = np.geomspace(0.4, 16.0, 24)  # FC-like: points with error bars
    dense = np.geomspace(0.4, 16.0, 200)  # ARX-like: a line with a band
    return [
        FrequencyResponseEstimate(
            omega=w,
            Hpe=p.Hpe(w),
            Hpx=p.Hpx(w),
            std_mag_Hpe=0.1 * np.abs(p.Hpe(w)),
            std_mag_Hpx=0.1 * np.abs(p.Hpx(w)),
            std_phase_Hpe=np.full(w.size, 5.0),
            std_phase_Hpx=np.full(w.size, 5.0),
            method=m,
        )
        for w, m in ((sparse, "fc"), (dense, "arx"))
    ]


def test_draws_the_responses_and_keeps_the_backend(tmp_path: Path) -> None:
    before = matplotlib.get_backend()
    matplotlib.use("template")  # a backend a notebook might hold, other than Agg
    try:
        pyplot = sys.modules.get("matplotlib.pyplot")
        figures = pyplot.get_fignums() if pyplot else []
        ests = _estimates()
        model = PilotModelParameters()
        fig = bode_plot(ests, model=model, path=tmp_path / "bode.png", title="t")
        # The backend and pyplot's figure list are as they were.
        assert matplotlib.get_backend() == "template"
        if pyplot:
            assert pyplot.get_fignums() == figures
    finally:
        matplotlib.use(before)
    assert isinstance(fig, Figure)
    assert (tmp_path / "bode.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["bode.png"]  # no temporary left
    mag_pe = fig.axes[0]
    assert mag_pe.get_title() == "Hpe" and fig.get_suptitle() == "t"
    # The magnitudes drawn are |H| of the estimates, at their frequencies.
    # (The first line of each size: error bars add their caps as lines of the same size.)
    drawn: dict[int, np.ndarray] = {}
    for line in mag_pe.get_lines():
        drawn.setdefault(line.get_xdata().size, line.get_ydata())
    assert_allclose(drawn[24], np.abs(ests[0].Hpe))
    assert_allclose(drawn[200], np.abs(ests[1].Hpe))
    assert_allclose(drawn[300], np.abs(model.Hpe(mag_pe.get_lines()[0].get_xdata())))


def test_refuses_what_it_cannot_draw() -> None:
    est = _estimates()[0]
    runs = FrequencyResponseEstimate(
        omega=est.omega, Hpe=np.stack([est.Hpe] * 2), Hpx=np.stack([est.Hpx] * 2)
    )
    with pytest.raises(ValueError, match=r"select a run with \.run\(i\)"):
        bode_plot([runs])
    with pytest.raises(ValueError, match="confidence must be in"):
        bode_plot([est], confidence=1.5)
    with pytest.raises(ValueError, match="1 labels for 2 estimates"):
        bode_plot(_estimates(), labels=["a"])
