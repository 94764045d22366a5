"""Measurement data: joint and tracker recordings, dataset directories, synchronisation, the
simulator.

Pipeline stage 3 (after :mod:`powerball_pin.model` and :mod:`powerball_pin.motion`).
Modules: :mod:`.logs` (``JointLog``, ``TrackerLog``), :mod:`.readers` (one module per file
format: the project's CSV, ROS bags, OptiTrack Motive, Vicon Nexus, Qualisys, C3D, laser-tracker
points), :mod:`.writers`, :mod:`.recording` (re-exports of the common names), :mod:`.dataset`,
:mod:`.synchronisation` (delay estimation), :mod:`.samples` (sample building), :mod:`.simulator`.
Importing this package loads none of its modules.
"""
