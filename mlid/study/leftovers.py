"""What killed writers leave behind: temporary names whose writer is gone.

:func:`identification.atomic.atomic_path` writes under a hidden temporary name
``.<stem>.<pid>-<8 hex>.part<suffix>`` and removes it on any exception, but a writer killed
with ``SIGKILL`` (or a power loss) leaves it; the report's staging folder
(:mod:`mlid.report.folder`) is named the same way. A name of that form whose process no
longer exists can only be such a leftover, and is removed before a study or a report writes
into the folder again. A name whose process is alive (another writer at work, or a reused
pid) is left alone.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from mlid.study.workers import process_alive

__all__ = ["remove_leftovers"]

_TEMPORARY = re.compile(r"^\..+\.(?P<pid>\d+)-[0-9a-f]{8}\.part(\.[^.]*)?$")


def remove_leftovers(folder: str | Path) -> list[Path]:
    """Remove the temporary files and folders of dead writers directly in ``folder``.

    Parameters
    ----------
    folder : path
        A study's directory, its ``chunks/`` or a report folder (nothing happens if it does
        not exist).

    Returns
    -------
    list of Path
        What was removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for path in folder.iterdir():
        match = _TEMPORARY.match(path.name)
        if match is None or process_alive(int(match["pid"])):
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        removed.append(path)
    return removed
