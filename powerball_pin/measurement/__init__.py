"""Measurement data: joint and tracker recordings, dataset directories, synchronisation, the simulator.

Pipeline stage 3 (after :mod:`powerball_pin.model` and :mod:`powerball_pin.motion`).
Modules: :mod:`.recording` (CSV and bag readers/writers), :mod:`.dataset`,
:mod:`.synchronisation` (delay estimation, sample building), :mod:`.simulator`.
Importing this package loads none of its modules.
"""
