"""The multilayer network of Fig. 3: one per subsystem, linear input and output units, sigmoid hidden.

"The NN of the subsystem i is of a multilayer type that uses a joint angle vector of the actual arm
as an input signal and task space coordinates of the virtual end-point as an output signal ... A
linear output function is used for the input and output units and a sigmoidal function is used for
the hidden units" (Sec. III-A.1). The n subsystem networks are independent; they are stored stacked,
(n, fan_in, fan_out) per layer, so that all of them run as one batched product.

The linear input units map the training domain of each joint onto [-1, 1] (fixed weights and
offsets, not trained), so that the logistic hidden units start away from saturation.

The input Jacobian is back-propagated by hand, for the l output coordinates of every subsystem at
once: with z_k = h_{k-1} W_k + b_k and h_k = σ(z_k), a row g of ∂o/∂z_k becomes
(g W_kᵀ) ⊙ σ(z_{k-1})(1 − σ(z_{k-1})) of ∂o/∂z_{k-1}; at the input units ∂x/∂θ = diag(1/scale).
The first rows, W_Lᵀ, are the same for every θ, so the pass costs about l forward products.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from vanet.arms.virtual import VirtualPoint
from vanet.errors import ArmArgumentError, ArmError
from vanet.networks.base import KinematicsNetwork


class MLPNetwork(KinematicsNetwork):
    """Fig. 3: n multilayer networks with m inputs, sigmoid hidden layers and l linear outputs.

    Args:
        points: The virtual end-points of the held subsystems.
        n_joints: m, the number of input units.
        task_dim: l, the number of output units per subsystem.
        hidden: Widths of the hidden layers.
        domain: (m, 2) range [rad] of each joint that the input units map onto [-1, 1]; default
            [-1, 1] itself (no scaling).
        generator: Random generator of the initial weights (uniform in ±1/sqrt(fan_in)).
        dtype: Dtype of the weights.

    Attributes:
        weights: Per layer (n, fan_in, fan_out) weights.
        biases: Per layer (n, 1, fan_out) biases.
    """

    kind = "mlp"
    figure = "Fig. 3"
    center: torch.Tensor  # buffers (m,): the input units' offsets and scales
    scale: torch.Tensor

    def __init__(
        self,
        points: Sequence[VirtualPoint],
        n_joints: int,
        task_dim: int,
        hidden: Sequence[int] = (64, 64),
        domain: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float64,
    ):
        super().__init__(points, n_joints, task_dim)
        if (
            not hidden
            or any(isinstance(h, bool) or not isinstance(h, int) for h in hidden)
            or min(hidden) < 1
        ):
            reason = f"the Fig. 3 network needs hidden layers of width >= 1, got {hidden}"
            raise ArmArgumentError(reason, "hidden", reason)
        if not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
            reason = f"must be a floating-point torch dtype, got {dtype!r}"
            raise ArmArgumentError(f"dtype: {reason}", "dtype", reason)
        self.hidden = tuple(hidden)
        if domain is None:
            domain = torch.tensor([[-1.0, 1.0]]).expand(n_joints, 2)
        if (
            domain.shape != (n_joints, 2)
            or not bool(torch.isfinite(domain).all())
            or not bool((domain[:, 0] < domain[:, 1]).all())
        ):
            reason = (
                f"expected ({n_joints}, 2) finite ranges with low < high, got {domain.tolist()}"
            )
            raise ArmArgumentError(f"domain: {reason}", "domain", reason)
        domain = domain.to(dtype)
        self.register_buffer("center", domain.mean(dim=-1))
        self.register_buffer("scale", (domain[:, 1] - domain[:, 0]) / 2)
        dims = [n_joints, *self.hidden, task_dim]
        n = self.n_points
        self.weights = nn.ParameterList(
            nn.Parameter(torch.empty(n, a, b, dtype=dtype)) for a, b in zip(dims[:-1], dims[1:])
        )
        self.biases = nn.ParameterList(
            nn.Parameter(torch.empty(n, 1, b, dtype=dtype)) for b in dims[1:]
        )
        self.reset_parameters(generator)

    def arguments(self) -> dict[str, Any]:
        """Points, sizes, hidden widths and dtype (the input units' domain is in the state)."""
        dtype = str(self.weights[0].dtype).removeprefix("torch.")
        return {**self._common_arguments(), "hidden": list(self.hidden), "dtype": dtype}

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Weights and biases uniform in ±1/sqrt(fan_in), as ``torch.nn.Linear``."""
        with torch.no_grad():
            for w, b in zip(self.weights, self.biases):
                bound = 1.0 / math.sqrt(w.shape[1])
                for p in (w, b):
                    u = torch.rand(p.shape, generator=generator, dtype=p.dtype)
                    p.copy_(bound * (2 * u - 1))

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Every subsystem's network: ``(B, m) -> (B, n, l)``."""
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        x = (theta - self.center.to(theta)) / self.scale.to(theta)  # linear input units
        h = x.expand(self.n_points, *x.shape)  # (n, B, m)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b.to(theta.dtype), h, w.to(theta.dtype))
            if k < last:
                h = torch.sigmoid(h)
        return h.transpose(0, 1)  # (B, n, l)

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Every subsystem's output and input Jacobian, back-propagated by hand (module docstring).

        Args:
            theta: (B, m) joint angles [rad].

        Returns:
            points (B, n, l) and jacobian (B, n, l, m), in θ's dtype and device, not requiring grad.
        """
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        n, (b, m) = self.n_points, theta.shape
        weights = [w.detach().to(theta.dtype) for w in self.weights]
        biases = [c.detach().to(theta.dtype) for c in self.biases]
        with torch.no_grad():
            scale = self.scale.to(theta)
            h = ((theta.detach() - self.center.to(theta)) / scale).expand(n, b, m)  # input units
            hidden = []
            for w, c in zip(weights[:-1], biases[:-1]):
                h = torch.sigmoid(torch.baddbmm(c, h, w))  # (n, B, width)
                hidden.append(h)
            out = torch.baddbmm(biases[-1], h, weights[-1])  # (n, B, l)
            grad = weights[-1].transpose(1, 2)[:, None]  # (n, 1, l, width): ∂o/∂h_{L-1}
            for w, h in zip(reversed(weights[:-1]), reversed(hidden)):
                grad = grad * torch.addcmul(h, h, h, value=-1.0)[:, :, None]  # ∂o/∂z = ∂o/∂h σ'(z)
                grad = grad.flatten(1, 2) @ w.transpose(1, 2)  # (n, B l, fan_in)
                grad = grad.view(n, b, -1, w.shape[1])
            jac = (grad / scale).permute(1, 0, 2, 3)  # (B, n, l, m)
        return out.transpose(0, 1), jac

    def select(self, indices: Sequence[int]) -> MLPNetwork:
        """The subsystems ``indices`` with copies of their own networks."""
        idx = list(indices)
        dtype = self.weights[0].dtype
        points = [self.points[i] for i in idx]
        net = MLPNetwork(points, self.n_joints, self.task_dim, self.hidden, dtype=dtype)
        with torch.no_grad():
            net.center.copy_(self.center)
            net.scale.copy_(self.scale)
            for dst, src in zip([*net.weights, *net.biases], [*self.weights, *self.biases]):
                dst.copy_(src[idx])
        return net.requires_grad_(self.weights[0].requires_grad).train(
            self.training
        )  # frozen stays so


__all__ = ["MLPNetwork"]
