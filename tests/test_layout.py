"""Package layout: identification stands alone (it works on recorded data, whoever flew it)."""

from __future__ import annotations

import subprocess
import sys


def test_identification_imports_neither_env_nor_agents() -> None:
    code = (
        "import sys, identification, identification.plotting; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('mlid_env', 'agents', 'gymnasium')]; "
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
