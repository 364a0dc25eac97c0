"""Fixtures of the polynomial-model tests (ARX, order search, PEM): a process of known answer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import scipy.signal

from identification import Episode
from identification.orders import ArxOrders
from identification.paper import RECOMMENDED_RATE
from identification.preprocessing import resample_episode


@dataclass(frozen=True)
class ArxProcess:
    """``A u = Be q^-2 e + Bx q^-4 (-x) + nw``: poles 0.8 and 0.6 exp(+-0.5j), ``dt`` 0.1 s.

    ``e`` and ``x`` are independent coloured noises (open loop), ``nw`` white: least squares is
    consistent for this process, and its FRFs are known exactly (:meth:`frf`).
    """

    A: np.ndarray
    Be: np.ndarray
    Bx: np.ndarray
    orders: ArxOrders
    dt: float = 0.1

    @property
    def theta(self) -> np.ndarray:
        """``[a_1..a_3, be_1, be_2, bx_1..bx_3]``, the layout of ``ArxModel.theta``."""
        return np.r_[self.A[1:], self.Be, self.Bx]

    def simulate(
        self, rng: np.random.Generator, runs: int, n: int, sigma: float = 0.1
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``u, e, x`` of shape (runs, n), the process started from rest."""
        shape = (runs, n)
        e = scipy.signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(shape), axis=-1)
        x = scipy.signal.lfilter([1.0, 0.3], [1.0, -0.7], rng.standard_normal(shape), axis=-1)
        nw = sigma * rng.standard_normal(shape)
        lf = scipy.signal.lfilter
        u = (
            lf(np.r_[np.zeros(self.orders.nk_e), self.Be], self.A, e, axis=-1)
            + lf(np.r_[np.zeros(self.orders.nk_x), self.Bx], self.A, -x, axis=-1)
            + lf([1.0], self.A, nw, axis=-1)
        )
        return u, e, x

    def frf(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Hpe = Be z^-nk_e / A`` and ``Hpx = Bx z^-nk_x / A`` at ``z = exp(j omega dt)``."""
        z = np.exp(-1j * omega * self.dt)
        a = np.polyval(self.A[::-1], z)
        he = np.polyval(self.Be[::-1], z) * z**self.orders.nk_e / a
        hx = np.polyval(self.Bx[::-1], z) * z**self.orders.nk_x / a
        return he, hx


@pytest.fixture(scope="session")
def arx_process() -> ArxProcess:
    """The known MISO ARX process of orders (3, 2, 3, 2, 4)."""
    return ArxProcess(
        A=np.poly([0.8, 0.6 * np.exp(0.5j), 0.6 * np.exp(-0.5j)]).real,
        Be=np.array([0.5, -0.3]),
        Bx=np.array([0.2, 0.4, 0.1]),
        orders=ArxOrders(na=3, nb_e=2, nb_x=3, nk_e=2, nk_x=4),
    )


@pytest.fixture(scope="session")
def arx_batch(arx_process: ArxProcess) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """400 realisations of 2000 samples of the known ARX process (seed 0)."""
    return arx_process.simulate(np.random.default_rng(0), 400, 2000)


@pytest.fixture(scope="session")
def paper_10hz(paper_runs: Episode) -> Episode:
    """The 300 paper runs resampled to the paper's recommended 10 Hz (Sec. IV.D)."""
    return resample_episode(paper_runs, RECOMMENDED_RATE)
