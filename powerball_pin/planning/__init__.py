"""Planning a measurement campaign: which static poses to measure, and the accuracy they will give.

:func:`powerball_pin.planning.campaign.plan_campaign` is the entry point; :mod:`.candidates`
(feasible poses), :mod:`.design` (the calibration's parameter set and Jacobian rows),
:mod:`.optimal_design` (D-optimal selection), :mod:`.prediction` (sigmas, held-out RMS) and
:mod:`.plan_files` (the outputs) are its parts. Importing the package loads nothing heavy.
"""
