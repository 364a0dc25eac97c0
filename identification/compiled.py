"""Arrays handed to the package's compiled (numba) kernels.

numba compiles one version of a kernel per argument type, and an array's type includes its
layout and whether it is writeable: a read-only Episode signal and a fresh array would each
cost a compilation (seconds, in every process whose cache lacks it), and a tuple mixing the
two cannot be indexed at all. Every kernel that only reads an array therefore receives it
through :func:`read_only_float64`, one type whatever the caller passes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["read_only_float64"]


def read_only_float64(a: ArrayLike) -> NDArray[np.float64]:
    """``a`` as a C-contiguous, read-only float64 view (copied only if it is not already
    C-contiguous float64), so that a compiled routine sees one array type whatever ``a`` is.

    Parameters
    ----------
    a : array_like
        The values.

    Returns
    -------
    ndarray of float64
        A view (``a``'s own memory where possible) with ``writeable`` False.
    """
    v = np.ascontiguousarray(a, dtype=float).view()
    v.flags.writeable = False
    return v
