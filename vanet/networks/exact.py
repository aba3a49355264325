"""The exact kinematics as a network (Sec. III-C.2: "to avoid computational error").

The paper builds the generation-mode networks from eqs. (20)/(21) directly, i.e. the Fig. 5(a)
network with its weights set to the link lengths. Here the arm model itself is the network: no
trainable parameters, outputs equal to the arm's forward kinematics.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms.planar import PlanarArm
from vanet.networks.base import KinematicsNetwork
from vanet.virtual import KinematicModel, VirtualPoint


class ExactNetwork(KinematicsNetwork):
    """Forward kinematics of ``arm`` at ``points`` as a (frozen) network.

    Args:
        arm: A kinematic model (``PlanarArm`` or ``ChainArm``).
        points: The virtual end-points of the held subsystems.
    """

    kind = "exact"

    def __init__(self, arm: KinematicModel, points: Sequence[VirtualPoint]):
        super().__init__(points, arm.n_joints, arm.task_dim)
        self.arm = arm

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eqs. (20)/(21) for every held point: ``(B, m) -> (B, n, l)``."""
        return self.arm.points(theta, self.points)

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The points and, for a :class:`PlanarArm`, its analytic Jacobians (else by autograd).

        The planar arm's :meth:`~vanet.arms.PlanarArm.points_and_jacobian` gives exactly what
        :meth:`forward` and the arm's ``jacobian`` give, from one pass over the joint positions.
        """
        if not isinstance(self.arm, PlanarArm):
            return super().points_and_jacobian(theta)
        with torch.no_grad():
            return self.arm.points_and_jacobian(theta, self.points)

    def select(self, indices: Sequence[int]) -> ExactNetwork:
        """The exact network of a subset of the subsystems."""
        return ExactNetwork(self.arm, [self.points[i] for i in indices])
