"""A study's start imports no scipy.signal (0.6-0.9 s), nor what it pulls in.

``identification.lti`` repeats the three forms of ``scipy.signal`` a study needs; every other
use imports it where it is called. These tests keep it so: one more module-level import on
the study's path would add its 0.6 s to every ``mlid reproduce`` again.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

_HEAVY = ("scipy.signal", "scipy.stats", "scipy.optimize", "scipy.interpolate", "scipy.ndimage")

_CHECK = """
import sys
{work}
heavy = sorted(m for m in {heavy!r} if m in sys.modules)
print(",".join(heavy))
"""


def _heavy_after(work: str) -> str:
    code = _CHECK.format(work=work, heavy=_HEAVY)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return proc.stdout.strip()


def test_the_commands_and_the_study_import_no_scipy_signal() -> None:
    work = "import mlid.cli, mlid.cli.reproduce, mlid.study, mlid.report, agents.simulation"
    assert _heavy_after(work) == ""


@pytest.mark.slow  # a fresh interpreter flies and identifies a chunk: make test-slow
def test_a_chunk_and_the_order_selection_import_no_scipy_signal() -> None:
    work = (
        "from mlid.study.settings import StudySettings\n"
        "from mlid.study.orders import choose_arx_orders\n"
        "from mlid.study.chunk import process_chunk\n"
        "s = StudySettings(runs=40, chunk_size=20)\n"
        "process_chunk(s.to_dict(), 1, choose_arx_orders(s))"
    )
    assert _heavy_after(work) == ""
