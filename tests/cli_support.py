"""Test support (not a test module): a refused ``mlid`` command line, ``from tests.cli_support
import refused``."""

from __future__ import annotations

import pytest

from mlid.cli import main


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], by: str = "mlid") -> str:
    """Run ``mlid argv``; assert exit status 2 and return stderr.

    ``by="mlid"``: a project error, the one line ``mlid: error: ...``; ``by="argparse"``:
    argparse's usage and ``error: argument ...``.
    """
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    if by == "mlid":
        assert err.startswith("mlid: error: ") and err.count("\n") == 1, err
    else:
        assert err.startswith("usage: mlid") and "error: argument" in err, err
    return err
