"""Motion for calibration runs: bounded-jerk profiles, trajectories, sequences, observability.

Pipeline stage 2 (after :mod:`powerball_pin.model`). Modules: :mod:`.profiles` (eq. 5.1),
:mod:`.trajectory`, :mod:`.sequences`, :mod:`.observability`. Importing this package
loads none of its modules.
"""
