"""Tuning for the paper's loop: the PID rule and the batch search of fuzzy factors.

* ``paper_pid``: the base PID gains by a stated rule (Table 2's PID row, solved for).
* ``batch``: N candidate fuzzy PIDs on the paper's plant at once (``FuzzyPIDBank``),
  with their step metrics computed as the run goes.
* ``search``: scipy's differential evolution over the fuzzy factors, the score, the
  Pareto front.
The CLI (``plc_runtime.commands.tune``) does the files; ``commands.tune_edit`` puts the
factors into the project file. Pure computation.
"""
