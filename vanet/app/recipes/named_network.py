"""What the runs share: the subsystems' network named by a config (``exact`` or a checkpoint)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError
from vanet.networks import ExactNetwork, KinematicsNetwork
from vanet.networks.persistence import load_network


def subsystem_network(
    source: str, arm: Any, points: Sequence[VirtualPoint], key: str
) -> KinematicsNetwork:
    """The network of the subsystems at ``points``, in that order.

    Args:
        source: ``exact`` (the arm's kinematics as a network, Sec. III-C.2) or the path of a
            training checkpoint (``runs/<name>/checkpoint.pt``) holding every point.
        arm: The actual arm (a checkpoint must have been trained for it).
        points: The virtual end-points, one per subsystem.
        key: The config key ``source`` came from, for the messages.

    Raises:
        CheckpointError: The checkpoint is missing, corrupt or was trained for another arm.
        ConfigError: It holds no subsystem for one of ``points``.
    """
    if source == "exact":
        return ExactNetwork(arm, points)
    net = load_network(source, arm=arm)
    missing = [p.label(arm.n_joints) for p in points if p not in net.points]
    if missing:
        raise ConfigError(f"{key}: {source} has no subsystem for {', '.join(missing)}")
    return net.select([net.points.index(p) for p in points])
