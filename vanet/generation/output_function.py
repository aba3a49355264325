"""The output function of the input units (24), its slope and its inverse."""

from __future__ import annotations

import torch


class OutputFunction:
    """Eq. (24) for fixed joint limits: θ_j = g_j(u_j) = r_j/2 sin u_j + r_j/2 + θ_j,min.

    (25) holds for any u. The constants r/2 and θ_min are kept per dtype and device, so that the
    generator's loop converts the limits once.

    Args:
        limits: (m, 2) joint limits (θ_min, θ_max) [rad]; r_j = θ_j,max - θ_j,min.
    """

    def __init__(self, limits: torch.Tensor):
        self.limits = limits
        self._constants: dict = {}

    def constants(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """θ_min (m,), r/2 (m,) and the largest r/2 (), in ``like``'s dtype and device."""
        key = (like.dtype, like.device)
        if key not in self._constants:  # ordinary tensors, also when first asked in inference mode
            with torch.inference_mode(False):
                limits = self.limits.to(dtype=like.dtype, device=like.device)
                half = 0.5 * (limits[:, 1] - limits[:, 0])
                self._constants[key] = (limits[:, 0], half, half.max())
        return self._constants[key]

    def __call__(self, u: torch.Tensor) -> torch.Tensor:
        """θ = ḡ(u) (8), (B, m) -> (B, m) [rad]."""
        lo, half, _ = self.constants(u)
        return half * torch.sin(u) + half + lo

    def slope(self, u: torch.Tensor) -> torch.Tensor:
        """The diagonal of ḡ' = dθ/du: r_j/2 cos u_j, (B, m); zero at the limits."""
        return self.constants(u)[1] * torch.cos(u)

    def inverse(self, theta: torch.Tensor) -> torch.Tensor:
        """The inverse u = ḡ^{-1}(θ) = asin(2 (θ - θ_min)/r - 1) in [-π/2, π/2], (B, m)."""
        lo, half, _ = self.constants(theta)
        return torch.asin(((theta - lo) / half - 1.0).clamp(-1.0, 1.0))


def output(u: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """Eq. (24): θ_j = g_j(u_j) = r_j/2 sin u_j + r_j/2 + θ_j,min, so (25) holds for any u.

    Args:
        u: (B, m) input-unit states.
        limits: (m, 2) joint limits (θ_min, θ_max) [rad]; r_j = θ_j,max - θ_j,min.

    Returns:
        (B, m) joint angles θ [rad].
    """
    return OutputFunction(limits)(u)


def output_inverse(theta: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """u(0) = ḡ^{-1}(θ(0)) = asin(2 (θ - θ_min)/r - 1) in [-π/2, π/2], (B, m)."""
    return OutputFunction(limits).inverse(theta)
