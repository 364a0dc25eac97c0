"""``python -m mlid``: the ``mlid`` command line."""

from mlid.cli import main

raise SystemExit(main())
