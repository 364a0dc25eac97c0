"""The project's exception types: every error a user can cause derives from :class:`MlidError`.

The ``mlid`` command line turns a :class:`MlidError` into a one-line message; any other
exception is a bug and keeps its traceback. Each class also derives from the built-in type
that describes it (``ValueError`` for bad values, ``OSError`` for files), so code that catches
the built-in type keeps working.
"""

from __future__ import annotations

__all__ = ["InputError", "MlidError"]


class MlidError(Exception):
    """Base of every error the user can cause and act on (bad input, bad file, bad settings)."""


class InputError(MlidError, ValueError):
    """An argument, signal or setting that cannot be used: the message says what was expected."""
