"""``python -m mlid``: the ``mlid`` command line."""

from mlid.cli import console

if __name__ == "__main__":  # not again in a spawned worker (Dask's), which imports this module
    console()
