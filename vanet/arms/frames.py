"""The poses of a serial chain's joint frames, batched: the frame computation of the URDF chains.

Body k's pose (k = 1 .. m) is the product of the joints' transforms,

.. math::  ⁰T_k(θ) = ⁰T_{k-1}(θ) X_k J_k(θ_k),
           J_k = 1 + sin θ_k K_k + (1 − cos θ_k) K_k²  (revolute, K_k = [a_k]×),
           J_k = Trans(θ_k a_k)  (prismatic),

with X_k the fixed pose of joint k's frame in body k-1's and a_k its unit axis. Each X_k J_k is
affine in (sin θ_k, 1 − cos θ_k, θ_k), so all m of them are one matrix product with a constant
basis (:func:`motion_basis`), and their running product is a prefix scan of ⌈log₂ m⌉ batched
4 × 4 products (:func:`chain_poses`). :class:`~vanet.dynamics.chain_dynamics.ChainDynamics` (the plant,
whose frames the control loop's points read too) and :class:`~vanet.arms.chain.ChainArm` (the
arm's points and Jacobians) compute their frames here.
"""

from __future__ import annotations

import torch

from vanet.arms import rotations


def motion_basis(tree: torch.Tensor, axes: torch.Tensor, revolute: torch.Tensor) -> torch.Tensor:
    """The constant map from (sin θ_k, 1 − cos θ_k, θ_k) to X_k (J_k − 1).

    Args:
        tree: (m, 4, 4) X_k, joint k's frame in body k-1's frame.
        axes: (m, 3) unit joint axes a_k in the joint frames.
        revolute: (m,) True for a revolute joint, False for a prismatic one.

    Returns:
        (m, 3, 16): ``coef (m, B, 3) @ basis`` flattened row by row is X_k J_k − X_k.
    """
    m = axes.shape[0]
    rev = revolute.to(axes)[:, None]
    k1 = rotations.hat(axes) * rev[..., None]  # [a]× for revolute joints, (m, 3, 3)
    basis = torch.zeros(m, 3, 4, 4, dtype=axes.dtype, device=axes.device)
    basis[:, 0, :3, :3], basis[:, 1, :3, :3] = k1, k1 @ k1
    basis[:, 2, :3, 3] = axes * (1 - rev)
    return (tree[:, None] @ basis).flatten(2)


def _prefix_product(local: torch.Tensor) -> torch.Tensor:
    """⁰T_k = T_1 ⋯ T_k along dim 0 in ⌈log₂ m⌉ batched products (Hillis-Steele scan).

    Round r multiplies the products of spans 2^r that have a left neighbour and keeps the first
    2^r, which are complete: ``(m, B, 4, 4) -> (m, B, 4, 4)``.
    """
    out, span, m = local, 1, local.shape[0]
    while span < m:
        out, span = torch.cat((out[:span], out[: m - span] @ out[span:]), 0), 2 * span
    return out


def chain_poses(theta: torch.Tensor, tree: torch.Tensor, basis: torch.Tensor) -> torch.Tensor:
    """⁰T_k(θ) of every body, joint-major: ``(B, m) -> (m, B, 4, 4)`` (module docstring).

    Args:
        theta: (B, m) joint coordinates [rad or m].
        tree: (m, 1, 4, 4) X_k, in θ's dtype and device.
        basis: (m, 3, 16) :func:`motion_basis` of the chain, in θ's dtype and device.
    """
    th = theta.T  # joint-major: the per-joint constants multiply whole batches
    coef = torch.stack((th.sin(), 1 - th.cos(), th), dim=-1)  # (m, B, 3)
    local = (coef @ basis).unflatten(-1, (4, 4)) + tree  # X_k J_k(θ_k)
    return _prefix_product(local)


__all__ = ["chain_poses", "motion_basis"]
