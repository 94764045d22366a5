"""Self-collision pairs of the URDF's collision cylinders, and the pairs a planner may skip.

The collision model is Pinocchio's, built from the ``<collision>`` elements of
:func:`~.urdf.urdf_from_model` (cylinders checked by hpp-fcl / coal). Geometry objects are grouped
by the URDF link that carries them; a *link pair* collides when any geometry of one touches any
of the other (``computeCollisions``, distance <= 0).

The pairs a planner may skip are MoveIt Setup Assistant's three kinds, computed here (not copied
from any configuration):

- ``Adjacent``: the two links are joined by one joint (a parent and its child in the chain), whose
  housings always touch;
- ``Always``: in collision in every sampled configuration (a planner could never move if it
  checked them);
- ``Never``: apart in every one of ``samples`` configurations drawn uniformly inside the joint
  limits (:meth:`RobotModel.random_configurations`).

"Never" is a sampling result, not a proof: with 10,000 samples (MoveIt's default) a pair that
collides in less than about 1 in 10,000 of the joint space may be missed. ``scripts/
check_collision_pairs.py`` re-checks the pairs on 100,000 other configurations.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .robot_model import DH_FLANGE_FRAME, RobotModel
from .urdf import urdf_from_model

DEFAULT_SAMPLES = 10_000
"""Random configurations the never-colliding pairs are sampled on (MoveIt Setup Assistant's
default)."""


@dataclass(frozen=True)
class DisabledPair:
    """Two links whose self-collision check a planner may skip, and why (``Adjacent``, ``Always``
    or ``Never``)."""

    link1: str
    link2: str
    reason: str


def collision_models(model: RobotModel) -> tuple[pin.Model, pin.GeometryModel]:
    """Pinocchio model and its collision model (the URDF's ``<collision>`` cylinders).

    Args:
        model: the robot.

    Returns:
        ``(pin_model, collision_model)``; the collision model has every pair of geometry objects on
        different links of which neither link is the other's parent (adjacent links removed).
    """
    urdf = urdf_from_model(model, meshes=False)  # the cylinders are the collision model
    pin_model = pin.buildModelFromXML(urdf)
    collision = pin.buildGeomFromUrdfString(pin_model, urdf, pin.GeometryType.COLLISION)
    links = geometry_links(pin_model, collision)
    adjacent = {frozenset(pair) for pair in adjacent_link_pairs(model)}
    for i in range(collision.ngeoms):
        for j in range(i + 1, collision.ngeoms):
            if links[i] != links[j] and frozenset((links[i], links[j])) not in adjacent:
                collision.addCollisionPair(pin.CollisionPair(i, j))
    return pin_model, collision


def geometry_links(pin_model: pin.Model, collision: pin.GeometryModel) -> list[str]:
    """The URDF link of each geometry object.

    Args:
        pin_model: the kinematic model.
        collision: its geometry model.

    Returns:
        One link name per geometry object, in order.
    """
    return [pin_model.frames[g.parentFrame].name for g in collision.geometryObjects]


def adjacent_link_pairs(model: RobotModel) -> list[tuple[str, str]]:
    """Links with collision geometry joined by one joint: ``base_link``-``link_1``,
    ``link_i``-``link_{i+1}``, ``link_6``-``dh_flange``.

    Args:
        model: the robot.

    Returns:
        The ``(parent, child)`` link names.
    """
    chain = ["base_link"] + [f"link_{i + 1}" for i in range(model.dof)] + [DH_FLANGE_FRAME]
    return list(itertools.pairwise(chain))


def link_collision_counts(
    model: RobotModel, configurations: np.ndarray
) -> dict[tuple[str, str], int]:
    """How many of ``configurations`` put each non-adjacent link pair in collision.

    Args:
        model: the robot.
        configurations: joint angles, rad, shape (n, dof).

    Returns:
        ``{(link_a, link_b): count}`` for every link pair with a collision pair, ``link_a`` the
        earlier link in the URDF.
    """
    pin_model, collision = collision_models(model)
    data, geometry_data = pin_model.createData(), pin.GeometryData(collision)
    links = geometry_links(pin_model, collision)
    pair_links = [(links[p.first], links[p.second]) for p in collision.collisionPairs]
    counts = dict.fromkeys(pair_links, 0)
    for q in np.asarray(configurations, dtype=float):
        pin.computeCollisions(pin_model, data, collision, geometry_data, q, False)
        hit = {
            pair_links[k]
            for k, result in enumerate(geometry_data.collisionResults)
            if result.isCollision()
        }
        for pair in hit:
            counts[pair] += 1
    return counts


def disabled_collision_pairs(
    model: RobotModel, samples: int = DEFAULT_SAMPLES, seed: int = 0
) -> list[DisabledPair]:
    """The link pairs a planner may skip: adjacent, always colliding, never colliding.

    Args:
        model: the robot.
        samples: random configurations (uniform in the joint limits) to sample on, >= 1.
        seed: seed of the generator (``numpy.random.default_rng``), so the result is reproducible.

    Returns:
        Adjacent pairs first, then the sampled ones in the URDF's link order.
    """
    configurations = model.random_configurations(samples, np.random.default_rng(seed))
    result = [DisabledPair(a, b, "Adjacent") for a, b in adjacent_link_pairs(model)]
    for (a, b), count in link_collision_counts(model, configurations).items():
        if count == 0:
            result.append(DisabledPair(a, b, "Never"))
        elif count == len(configurations):
            result.append(DisabledPair(a, b, "Always"))
    return result
