r"""The structurally customised network of Fig. 5(a), eqs. (20)/(21), and what Fig. 5(b) shares.

Both Fig. 5 networks have the same first three layers, with fixed weights 1.0:

1. m linear input units, the joint angles θ_1 .. θ_m;
2. m linear units summing them, φ_k = Σ_{j<=k} θ_j;
3. 2m sinusoidal units, cos φ_k = sin(φ_k + π/2) and sin φ_k.

The third→fourth-layer weights are the only trainable ones. A weight w connects the pair (cos φ_k,
sin φ_k) to a fourth-layer pair (x, y) of units: one weight per link term l_k (cos φ_k, sin φ_k) of
(20)/(21), where one l_k multiplies both coordinates. In Fig. 5(a) every subsystem i has its own
weights w^i_1 .. w^i_k for the links up to its point, and its outputs sum them with weight 1.0:

.. math::

    x_v^i = \sum_{k=1}^{K_i} w^i_k \cos φ_k, \qquad y_v^i = \sum_{k=1}^{K_i} w^i_k \sin φ_k.

A point at fraction a along link K (a midpoint) is X = P_{K-1} + a l_K (cos φ_K, sin φ_K), so its
last weight learns a l_K; :meth:`SinusoidalNetwork.learned_link_lengths` divides it back out.

Both networks (and the planar arm itself) are linear in the sinusoidal units: x_v^i = Σ_k C_ik
(cos φ_k, sin φ_k) with an (n, m) coefficient matrix C, so that, as ∂φ_k/∂θ_j = 1 for j <= k,

.. math::

    \frac{∂x_v^i}{∂θ_j} = -\sum_{k >= j} C_{ik} \sin φ_k, \qquad
    \frac{∂y_v^i}{∂θ_j} = \sum_{k >= j} C_{ik} \cos φ_k:

points and Jacobians are one matrix product of [cos φ | sin φ] (:func:`sinusoidal_form`).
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


def point_tag(point: VirtualPoint, n_links: int) -> str:
    """A short name of a point without spaces, for weight names: ``joint2``, ``link3@0.5``."""
    if point.at == 1.0:
        return point.label(n_links).replace(" ", "")
    return f"link{point.link}@{point.at:g}"


def sinusoidal_form(
    coefficients: torch.Tensor, links: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The matrix that maps the sinusoidal units to every point and its Jacobian in one product.

    Row block k of the matrix holds what cos φ_k (then sin φ_k, then θ_k) contributes to the
    points x_v^i = Σ_k C_ik (cos φ_k, sin φ_k) and to their Jacobians (module docstring); with
    ``links`` every point gets a third coordinate, its link's angle φ_{k_i} = Σ_{j <= k_i} θ_j,
    whose Jacobian row is constant (the bias).

    Args:
        coefficients: (n, m) C [m].
        links: (n,) 0-based link k_i of each point's angle coordinate, or None (positions only).

    Returns:
        matrix (2m, or 3m with ``links``; n l (1 + m)) and bias (n l (1 + m),) or None, for
        :func:`sinusoidal_kinematics`.
    """
    n, m = coefficients.shape
    l = 2 if links is None else 3
    j = torch.arange(m, device=coefficients.device)
    moves = (j[:, None] >= j[None, :]).to(coefficients)  # (k, j): θ_j turns link k's angle
    spread = (coefficients[:, :, None] * moves).transpose(0, 1)  # (k, n, j): C_ik [j <= k]
    rows = (3 if links is not None else 2) * m
    pts = coefficients.new_zeros(rows, n, l)
    jac = coefficients.new_zeros(rows, n, l, m)
    pts[:m, :, 0] = pts[m : 2 * m, :, 1] = coefficients.T  # cos φ_k -> x, sin φ_k -> y
    jac[m : 2 * m, :, 0] = -spread  # sin φ_k -> ∂x/∂θ_j
    jac[:m, :, 1] = spread  # cos φ_k -> ∂y/∂θ_j
    bias = None
    if links is not None:
        pts[2 * m :, :, 2] = moves[links].T  # θ_j -> φ_{k_i}
        const = coefficients.new_zeros(n, l, m)
        const[:, 2] = moves[links]
        bias = torch.cat((coefficients.new_zeros(n * l), const.flatten()))
    return torch.cat((pts.flatten(1), jac.flatten(1)), dim=1), bias


def sinusoidal_kinematics(
    theta: torch.Tensor, matrix: torch.Tensor, bias: torch.Tensor | None, n: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Points and Jacobians of a :func:`sinusoidal_form`: ``(B, m) -> ((B, n, l), (B, n, l, m))``.

    φ = cumsum θ (layer 2), [cos φ | sin φ (| θ)] (layer 3), then one product with ``matrix``
    (in θ's dtype and device).
    """
    b, m = theta.shape
    phi = torch.cumsum(theta, dim=-1)
    units = [phi.cos(), phi.sin()] + ([theta] if bias is not None else [])
    inputs = torch.cat(units, dim=-1)  # (B, 2m or 3m)
    # One (1, k) @ (k, N) product per element (a batched product, not one (B, k) @ (k, N)): the
    # library's (B, k) matrix product rounds differently for different B, this one does not, so
    # an element's motion is bitwise the one it has alone (tests: batched = looped).
    out = torch.bmm(inputs[:, None, :], matrix.expand(b, -1, -1))[:, 0]
    if bias is not None:
        out = out + bias
    nl = matrix.shape[1] // (1 + m)
    l = nl // n
    return out[:, :nl].view(b, n, l), out[:, nl:].view(b, n, l, m)


class SinusoidalNetwork(KinematicsNetwork):
    """Layers 1-3 of Fig. 5 and its trainable third→fourth-layer weights (base of 5(a) and 5(b)).

    The trainable weights are one flat vector; weight p belongs to link ``weight_link[p]`` and
    learns ``weight_fraction[p]`` times that link's length. ``contributions`` (n, n_w) says which
    weights output i depends on. A subclass says how the weights are wired (:meth:`_wiring`) and
    how the fourth layer feeds the outputs (:meth:`forward`).

    Args:
        points: The virtual end-points of the held subsystems.
        n_joints: m.
        task_dim: l; the Fig. 5 networks model planar positions, so it must be 2.
        init: (low, high): initial weights uniform in [low, high) (the paper: [0, 1]).
        generator: Random generator of the initial weights.
        dtype: Dtype of the weights.

    Attributes:
        weight: (n_w,) the trainable weights [m].
        weight_names: A name per weight (TensorBoard tags).
    """

    #: The paper's figure, for plots.
    figure: str = ""
    weight_link: torch.Tensor  # buffers (n_w,) and (n, n_w), see __init__
    weight_fraction: torch.Tensor
    contributions: torch.Tensor

    def __init__(
        self,
        points: Sequence[VirtualPoint],
        n_joints: int,
        task_dim: int = 2,
        init: tuple[float, float] = (0.0, 1.0),
        generator: torch.Generator | None = None,
        dtype: torch.dtype = torch.float64,
    ):
        if task_dim != 2:
            reason = f"the Fig. 5 networks model planar positions (l = 2), got l = {task_dim}"
            raise ArmArgumentError(reason, "task_dim", reason)
        super().__init__(points, n_joints, task_dim)
        lo, hi = init
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            reason = f"(low, high) must be finite with low < high, got {list(init)}"
            raise ArmArgumentError(f"init: {reason}", "init", reason)
        if not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
            reason = f"must be a floating-point torch dtype, got {dtype!r}"
            raise ArmArgumentError(f"dtype: {reason}", "dtype", reason)
        links, fractions, names, contributions = self._wiring()
        self.weight_names = tuple(names)
        self.init = init
        self.register_buffer("weight_link", torch.tensor(links), persistent=False)
        self.register_buffer(
            "weight_fraction", torch.tensor(fractions, dtype=dtype), persistent=False
        )
        self.register_buffer("contributions", contributions.to(dtype), persistent=False)
        self.weight = nn.Parameter(torch.empty(len(names), dtype=dtype))
        self._form: tuple | None = None  # (key, matrix) of points_and_jacobian
        self.reset_parameters(generator)

    def _wiring(self) -> tuple[list[int], list[float], list[str], torch.Tensor]:
        """Per weight its link (1-based), fraction and name; and the (n, n_w) contributions."""
        raise NotImplementedError

    def arguments(self) -> dict[str, Any]:
        """Points, sizes, the initial weights' range and dtype."""
        dtype = str(self.weight.dtype).removeprefix("torch.")
        return {**self._common_arguments(), "init": list(self.init), "dtype": dtype}

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Initial weights uniform in [low, high) of ``init``."""
        lo, hi = self.init
        with torch.no_grad():
            u = torch.rand(self.weight.shape, generator=generator, dtype=self.weight.dtype)
            self.weight.copy_(lo + (hi - lo) * u)

    def weight_targets(self, lengths: torch.Tensor) -> torch.Tensor:
        """The value each weight converges to, fraction x link length: ``(m,) -> (n_w,)`` [m]."""
        return self.weight_fraction * lengths.to(self.weight)[self.weight_link - 1]

    def set_link_lengths(self, lengths: torch.Tensor) -> None:
        """Set every weight to its target (the exact kinematics, as in Sec. III-C.2)."""
        with torch.no_grad():
            self.weight.copy_(self.weight_targets(lengths))

    def learned_link_lengths(self) -> torch.Tensor:
        """Each subsystem's estimate of each link length, (n, m) [m]; NaN for links past its point.

        Row i divides the weights output i uses on link k by the fractions of link k they stand for.
        """
        onehot = nn.functional.one_hot(self.weight_link - 1, self.n_joints).to(self.weight)
        w = self.weight.detach()
        num = self.contributions @ (w[:, None] * onehot)  # (n, m)
        den = self.contributions @ (self.weight_fraction[:, None] * onehot)
        return torch.where(den > 0, num / torch.where(den > 0, den, 1.0), torch.nan)

    def terms(self, theta: torch.Tensor) -> torch.Tensor:
        """Layers 1-4: every weighted link term w_p (cos φ_k, sin φ_k): ``(B, m) -> (B, n_w, 2)``."""
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        phi = torch.cumsum(theta, dim=-1)  # (B, m) layer 2
        units = torch.stack((phi.cos(), phi.sin()), dim=-1)  # (B, m, 2) layer 3
        return self.weight.to(theta.dtype)[:, None] * units[:, self.weight_link - 1]

    def coefficients(self) -> torch.Tensor:
        """C (n, m) [m]: output i is Σ_k C_ik (cos φ_k, sin φ_k), the weights on link k it sums."""
        onehot = nn.functional.one_hot(self.weight_link - 1, self.n_joints).to(self.weight)
        return self.contributions @ (self.weight.detach()[:, None] * onehot)

    def points_and_jacobian(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Outputs and input Jacobians in closed form (module docstring), one matrix product.

        Args:
            theta: (B, m) joint angles [rad].

        Returns:
            points (B, n, 2) [m] and jacobian (B, n, 2, m) [m/rad], in θ's dtype and device, not
            requiring grad. The matrix is rebuilt whenever the weights change.
        """
        if theta.ndim != 2 or theta.shape[-1] != self.n_joints:
            raise ArmError(f"theta must have shape (B, {self.n_joints}), got {tuple(theta.shape)}")
        w = self.weight
        key = (w.data_ptr(), w._version, theta.dtype, theta.device)
        if self._form is None or self._form[0] != key:
            with torch.no_grad():
                matrix, _ = sinusoidal_form(self.coefficients().to(theta))
            self._form = (key, matrix)
        with torch.no_grad():
            return sinusoidal_kinematics(theta.detach(), self._form[1], None, self.n_points)


class CumulativeNetwork(SinusoidalNetwork):
    """Fig. 5(a), eqs. (20)/(21): every subsystem sums its own weighted link terms.

    Subsystem i with its point on link K (fraction a) has K weights w^i_1 .. w^i_K, learning
    l_1 .. l_{K-1} and a l_K; n subsystems on joints 2 .. m and the end-effector have m(m+1)/2.
    Arguments as :class:`SinusoidalNetwork`.
    """

    kind = "cumulative"
    figure = "Fig. 5(a)"

    def _wiring(self):
        rows, links, fractions, names = [], [], [], []
        for i, p in enumerate(self.points):
            for k in range(1, p.link + 1):
                rows.append(i)
                links.append(k)
                fractions.append(p.at if k == p.link else 1.0)
                names.append(f"{point_tag(p, self.n_joints)}/link{k}")
        contributions = torch.zeros(self.n_points, len(rows))
        contributions[torch.tensor(rows, dtype=torch.long), torch.arange(len(rows))] = 1.0
        return links, fractions, names, contributions

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eqs. (20)/(21): ``(B, m) -> (B, n, 2)`` [m]; layer 5 sums each subsystem's terms."""
        return torch.einsum("ip,bpd->bid", self.contributions.to(theta.dtype), self.terms(theta))

    def select(self, indices: Sequence[int]) -> CumulativeNetwork:
        """The subsystems ``indices`` with copies of their own weights."""
        points = [self.points[i] for i in indices]
        net = CumulativeNetwork(
            points, self.n_joints, self.task_dim, self.init, dtype=self.weight.dtype
        )
        keep = self.contributions[list(indices)] > 0  # (n', n_w): weights of each kept subsystem
        with torch.no_grad():
            net.weight.copy_(torch.cat([self.weight[row] for row in keep]))
        return net.requires_grad_(self.weight.requires_grad).train(self.training)  # frozen stays so


__all__ = [
    "CumulativeNetwork",
    "SinusoidalNetwork",
    "point_tag",
    "sinusoidal_form",
    "sinusoidal_kinematics",
]
