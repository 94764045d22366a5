"""``powerball demo``: the main job on the embedded default model.

Today it builds the nominal Powerball model, writes its URDF and checks
Pinocchio against the independent DH forward kinematics on the thesis's
Table 4.2 configuration and on random configurations.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..dh_kinematics import forward_kinematics_dh
from ..kinematics import Kinematics
from ..model_file import default_model, model_to_yaml
from ..urdf import urdf_from_model

THESIS_TABLE_4_2 = np.array([-1.950, -0.717, -2.081, 2.575, 1.634, 0.938])


def register(subparsers: argparse._SubParsersAction) -> None:
    demo = subparsers.add_parser("demo", help="run the main job on the embedded Powerball model")
    demo.add_argument("-o", "--output", metavar="DIR", default="demo-output",
                      help="output directory (default: demo-output)")
    demo.add_argument("--seed", type=int, default=0, help="random seed")
    demo.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    model = default_model()
    (out / "model.yaml").write_text(model_to_yaml(model, "Nominal model written by powerball demo"))
    (out / "robot.urdf").write_text(urdf_from_model(model))
    kinematics = Kinematics(model)
    pose = kinematics.transform_frame_to_world(THESIS_TABLE_4_2)
    print(f"model {model.name}: {model.dof} joints, URDF and model file in {out}/")
    print("flange pose for thesis Table 4.2 angles (mm):",
          np.array2string(pose[:3, 3] * 1000, precision=3))
    rng = np.random.default_rng(args.seed)
    q = model.random_configurations(1000, rng)
    error = np.abs(kinematics.transforms_frame_to_world(q) - forward_kinematics_dh(model, q)).max()
    print(f"Pinocchio vs NumPy DH FK on 1000 random configurations: max |dT| = {error:.2e}")
    return 0
