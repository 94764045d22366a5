"""The robot model: DH table and frames, model files, generated URDF, NumPy DH chain, Pinocchio
kinematics.

Pipeline stage 1. Modules: :mod:`.robot_model` (the data types), :mod:`.model_file`
(YAML with units), :mod:`.urdf` (URDF text), :mod:`.dh_kinematics` (batched NumPy FK),
:mod:`.transforms` (rotations, poses), :mod:`.kinematics` (Pinocchio FK and Jacobians).
Imports nothing from the rest of the package. Importing this package loads none of its
modules: import the module you need.
"""
