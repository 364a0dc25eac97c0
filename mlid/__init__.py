"""The application package: the seed paper's study and report, pilot comparison, the CLI.

* :mod:`~mlid.study` -- the Monte Carlo study of Sec. V, in chunks, resumable;
* :mod:`~mlid.report` -- its report (Table 3, Figs. 8-15);
* :mod:`~mlid.compare` -- several pilots identified alike and compared;
* :mod:`~mlid.cli` -- the ``mlid`` command line (``python -m mlid``);
* :mod:`~mlid.shipped` -- the scripts that regenerate the shipped RL agents.

The packages depend one way: :mod:`identification` (recorded data in, estimates out) <-
:mod:`mlid_env` (the task) <- :mod:`agents` (the pilots) <- :mod:`mlid`.
"""
