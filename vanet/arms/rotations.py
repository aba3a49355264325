r"""Rotations SO(3): the exponential and logarithm maps and their Jacobians, batched in torch.

A rotation vector φ ∈ R³ (axis times angle θ = |φ| [rad]) and a rotation matrix R are related by
Rodrigues' formula, with [φ]× the skew matrix of φ (:func:`hat`):

.. math::
    R = \exp[φ]_× = I + \frac{\sin θ}{θ} [φ]_× + \frac{1 - \cos θ}{θ^2} [φ]_×^2 .

:func:`log` is its inverse on the principal branch θ ∈ [0, π]. The right Jacobian J_r(φ) relates a
change of φ to a rotation in the body frame, exp(φ + dφ) = exp(φ) exp(J_r(φ) dφ) to first order, and
the left one to a rotation in the fixed frame, exp(φ + dφ) = exp(J_l(φ) dφ) exp(φ):

.. math::
    J_r(φ) = I - \frac{1 - \cos θ}{θ^2} [φ]_× + \frac{θ - \sin θ}{θ^3} [φ]_×^2, \qquad
    J_r^{-1}(φ) = I + \tfrac12 [φ]_× + \left(\frac{1}{θ^2} - \frac{\cot(θ/2)}{2θ}\right) [φ]_×^2,

and J_l(φ) = J_r(-φ). Every coefficient switches to its Taylor series for small θ, so that values
and autograd gradients stay finite at θ = 0; :func:`log` reads the axis from the symmetric part of R
when θ is near π, where sin θ → 0 leaves the antisymmetric part without precision. J_r^{-1} is
finite on the whole principal branch (its only singularity is θ = 2π).

Shapes: vectors (..., 3), matrices (..., 3, 3); results keep the input's dtype and device.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch

from vanet.errors import ArmArgumentError, ParameterError

#: Below this angle [rad] the coefficients use their Taylor series (the truncation error of the
#: series kept is below θ⁶/1000 ~ 1e-27, far under float64 rounding).
SMALL = 1e-4
#: Above this angle [rad] :func:`log` takes the axis from the symmetric part of R.
NEAR_PI = 2.0


def _constant(kind: str, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """The (3, 9) map v -> [v]× (flattened), its (9, 3) ``vee`` (halved) or the (3, 3) identity.

    Made once per dtype and device; the maps have one ±1 (±½) per output, so that a product with
    them is exact: the same numbers as indexing the entries.
    """
    key = (kind, dtype, device)
    if key not in _CONSTANTS:  # an ordinary tensor, also when first asked in inference mode
        with torch.inference_mode(False):
            if kind == "eye":
                value = torch.eye(3, dtype=dtype, device=device)
            else:  # [v]× = (v @ G).view(3, 3) and vee(m) = m.flatten() @ Gᵀ / 2
                value = torch.zeros(3, 9, dtype=dtype, device=device)
                for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
                    value[k, 3 * i + j], value[k, 3 * j + i] = -1.0, 1.0
                value = value if kind == "hat" else 0.5 * value.mT.contiguous()
            _CONSTANTS[key] = value
    return _CONSTANTS[key]


_CONSTANTS: dict = {}


def _eye(like: torch.Tensor) -> torch.Tensor:
    return _constant("eye", like.dtype, like.device)


def hat(v: torch.Tensor) -> torch.Tensor:
    """The skew matrix [v]× with [v]× w = v × w: (..., 3) -> (..., 3, 3)."""
    return (v @ _constant("hat", v.dtype, v.device)).unflatten(-1, (3, 3))


def vee(m: torch.Tensor) -> torch.Tensor:
    """The vector v of the antisymmetric part of ``m`` (vee of [v]× is v): (..., 3, 3) -> (..., 3)."""
    return m.flatten(-2) @ _constant("vee", m.dtype, m.device)  # ½ (m_21 - m_12, ...), exact


class _Angle(NamedTuple):
    """θ and the terms of the coefficients of rotation vectors, each (..., 1, 1).

    θ² (``t2``), θ (``t``, 1 where θ is small), the mask of small θ, θ² safe (``big``, 1 where
    small), and which branches the batch needs: ``series``, ``closed`` or ``both``.
    """

    t2: torch.Tensor
    t: torch.Tensor
    small: torch.Tensor
    big: torch.Tensor
    needs: str


def _angle(phi: torch.Tensor) -> _Angle:
    """:class:`_Angle` of φ (..., 3); one host sync decides which branches are evaluated."""
    t2 = (phi * phi).sum(-1)[..., None, None]
    small = t2 < SMALL**2
    if not bool(small.any()):  # the safe values equal t2 where no θ is small
        return _Angle(t2, t2.sqrt(), small, t2, "closed")
    needs = "series" if bool(small.all()) else "both"
    return _Angle(
        t2, torch.where(small, torch.ones_like(t2), t2).sqrt(), small, t2.where(~small, 1), needs
    )


def _pick(ang: _Angle, series: Callable[[], torch.Tensor], closed: Callable[[], torch.Tensor]):
    """torch.where(small, series, closed), evaluating only the branches some element takes."""
    if ang.needs == "closed":
        return closed()
    if ang.needs == "series":
        return series()
    return torch.where(ang.small, series(), closed())


def _sinc(ang: _Angle) -> torch.Tensor:
    """The sinc sin θ/θ (..., 1, 1)."""
    t2, t = ang.t2, ang.t
    return _pick(ang, lambda: 1 - t2 / 6 + t2 * t2 / 120, lambda: torch.sin(t) / t)


def _cosc(ang: _Angle) -> torch.Tensor:
    """(1 - cos θ)/θ² (..., 1, 1)."""
    t2, t = ang.t2, ang.t
    return _pick(ang, lambda: 0.5 - t2 / 24 + t2 * t2 / 720, lambda: (1 - torch.cos(t)) / ang.big)


def exp(phi: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula R = exp[φ]×: (..., 3) -> (..., 3, 3)."""
    ang = _angle(phi)
    a, b = _sinc(ang), _cosc(ang)
    k = hat(phi)
    return _eye(phi) + a * k + b * (k @ k)


def angle(r: torch.Tensor) -> torch.Tensor:
    """The rotation angle θ ∈ [0, π] of R [rad]: (..., 3, 3) -> (...); accurate for every θ."""
    c = 0.5 * (r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1)
    s = vee(r).norm(dim=-1)
    return torch.atan2(s, c)


def angle_between(phi: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
    """The angle [rad] of exp(φ)ᵀ exp(φ'), both exponentials in one: (..., 3), (..., 3) -> (...)."""
    both = exp(torch.stack(torch.broadcast_tensors(phi, other)))
    return angle(both[0].mT @ both[1])


def log(r: torch.Tensor) -> torch.Tensor:
    """The rotation vector φ of R on the principal branch |φ| <= π: (..., 3, 3) -> (..., 3).

    At θ = π both ±φ are logarithms; the sign then follows the antisymmetric part's rounding.
    """
    c = (0.5 * (r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1)).clamp(-1.0, 1.0)
    v = vee(r)  # sin θ · axis
    s2 = (v * v).sum(-1)
    nonzero = s2 > 0
    s = torch.where(nonzero, torch.where(nonzero, s2, 1.0).sqrt(), 0.0)  # |v|, finite gradient
    t = torch.atan2(s, c)
    small = s2 < SMALL**2  # sin θ below SMALL: θ small (or near π, the next branch)
    near_pi = t > NEAR_PI
    # θ / sin θ, by its series where sin θ is small.
    if not bool(small.any()):  # the same numbers as the where below, without the series
        ratio = t / s
    else:
        ratio = torch.where(small, 1 + s2 / 6 + 7 * s2 * s2 / 360, t / torch.where(small, 1.0, s))
    regular = ratio[..., None] * v
    if not bool(near_pi.any()):
        return regular
    # Near π: (R + Rᵀ)/2 = cos θ I + (1 - cos θ) k kᵀ; take k from its largest diagonal entry.
    eye = _eye(r)
    scale = torch.where(near_pi, 1 - c, 1.0)[..., None, None]
    kk = (0.5 * (r + r.mT) - c[..., None, None] * eye) / scale
    i = kk.diagonal(dim1=-2, dim2=-1).argmax(-1)[..., None]  # k_i² >= 1/3 there
    col = torch.take_along_dim(kk, i[..., None].expand(*i.shape[:-1], 3, 1), -1)[..., 0]
    kii = torch.take_along_dim(col, i, -1)
    k = col / torch.where(near_pi[..., None], kii, 1.0).clamp_min(1e-300).sqrt()
    k = torch.where((k * v).sum(-1, keepdim=True) < 0, -k, k)
    return torch.where(near_pi[..., None], t[..., None] * k, regular)


def _gamma(ang: _Angle) -> torch.Tensor:
    """(θ - sin θ)/θ³ (..., 1, 1)."""
    t2, t = ang.t2, ang.t
    return _pick(
        ang, lambda: 1 / 6 - t2 / 120 + t2 * t2 / 5040, lambda: (t - torch.sin(t)) / (ang.big * t)
    )


def _beta(phi: torch.Tensor) -> torch.Tensor:
    """1/θ² - cot(θ/2)/(2θ) (..., 1, 1), the coefficient of [φ]×² in J_r^{-1}(φ)."""
    ang = _angle(phi)
    t2, t = ang.t2, ang.t
    return _pick(
        ang,
        lambda: 1 / 12 + t2 / 720 + t2 * t2 / 30240,
        lambda: 1 / ang.big - torch.cos(t / 2) / (2 * t * torch.sin(t / 2)),
    )


def exp_and_right_jacobian(phi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`exp` and :func:`right_jacobian` of φ (..., 3) with one θ, [φ]× and [φ]×²."""
    ang = _angle(phi)
    a, b = _sinc(ang), _cosc(ang)
    k = hat(phi)
    k2 = k @ k
    eye = _eye(phi)
    return eye + a * k + b * k2, eye - b * k + _gamma(ang) * k2


def right_jacobian(phi: torch.Tensor) -> torch.Tensor:
    """J_r(φ): exp(φ + dφ) = exp(φ) exp(J_r(φ) dφ) to first order. (..., 3) -> (..., 3, 3)."""
    ang = _angle(phi)
    alpha = _cosc(ang)
    k = hat(phi)
    return _eye(phi) - alpha * k + _gamma(ang) * (k @ k)


def right_jacobian_inverse(phi: torch.Tensor) -> torch.Tensor:
    """J_r(φ)^{-1} in closed form, finite for |φ| < 2π. (..., 3) -> (..., 3, 3)."""
    k = hat(phi)
    return _eye(phi) + 0.5 * k + _beta(phi) * (k @ k)


def left_jacobian(phi: torch.Tensor) -> torch.Tensor:
    """J_l(φ) = J_r(-φ): exp(φ + dφ) = exp(J_l(φ) dφ) exp(φ). (..., 3) -> (..., 3, 3)."""
    return right_jacobian(-phi)


def left_jacobian_inverse(phi: torch.Tensor) -> torch.Tensor:
    """J_l(φ)^{-1} = J_r(-φ)^{-1}. (..., 3) -> (..., 3, 3)."""
    return right_jacobian_inverse(-phi)


def from_rpy(rpy: Sequence[float] | torch.Tensor, like: torch.Tensor | None = None) -> torch.Tensor:
    """The URDF convention Rz(yaw) Ry(pitch) Rx(roll) of (roll, pitch, yaw) [rad]: (..., 3, 3)."""
    angles = torch.as_tensor(rpy, dtype=torch.float64 if like is None else like.dtype)
    r, p, y = angles.unbind(-1)
    unit = torch.eye(3, dtype=angles.dtype, device=angles.device)
    rz, ry, rx = (exp(a[..., None] * unit[i]) for a, i in ((y, 2), (p, 1), (r, 0)))
    return rz @ ry @ rx


def from_quaternion(q: Sequence[float] | torch.Tensor, like: torch.Tensor | None = None):
    """R of a quaternion (x, y, z, w) (ROS order), normalised first: (..., 4) -> (..., 3, 3)."""
    quat = torch.as_tensor(q, dtype=torch.float64 if like is None else like.dtype)
    quat = quat / quat.norm(dim=-1, keepdim=True)
    vec, w = quat[..., :3], quat[..., 3:]
    # φ = 2 atan2(|v|, w) v/|v|: the shorter of the two rotations (w >= 0 after a sign flip)
    vec = torch.where(w < 0, -vec, vec)
    n = vec.norm(dim=-1, keepdim=True)
    half = torch.atan2(n, w.abs())
    scale = torch.where(n > SMALL, 2 * half / n.clamp_min(SMALL), 2 / w.abs().clamp_min(0.5))
    return exp(scale * vec)


def random(n: int, generator: torch.Generator | None = None, dtype=torch.float64) -> torch.Tensor:
    """Random rotations, uniform on SO(3) (normalised Gaussian quaternions): (n, 3, 3)."""
    q = torch.randn(n, 4, generator=generator, dtype=dtype)
    return from_quaternion(q)


@dataclasses.dataclass(frozen=True)
class OrientationConfig:
    """A target orientation R* in the base frame: exactly one of three ways to write it.

    Attributes:
        rpy: Roll, pitch, yaw [rad]: R* = Rz(yaw) Ry(pitch) Rx(roll) (the URDF convention).
        quaternion: (x, y, z, w), the ROS order, of unit norm (to 1e-3; normalised).
        rotvec: The rotation vector φ* [rad] (axis times angle).
    """

    rpy: tuple[float, float, float] | None = None
    quaternion: tuple[float, float, float, float] | None = None
    rotvec: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Exactly one of the three, finite; a quaternion of unit norm."""
        given = [k for k in ("rpy", "quaternion", "rotvec") if getattr(self, k) is not None]
        if len(given) != 1:
            message = f"give exactly one of rpy, quaternion, rotvec (got {given or 'none'})"
            raise ArmArgumentError(message, "rpy", message)
        values = getattr(self, given[0])
        size = 4 if given[0] == "quaternion" else 3
        if len(values) != size or not all(math.isfinite(v) for v in values):
            raise ParameterError(f"{given[0]}: must be {size} finite numbers, got {list(values)}")
        if self.quaternion is not None:
            norm = math.sqrt(sum(v * v for v in self.quaternion))
            if not abs(norm - 1.0) <= 1e-3:
                raise ParameterError(
                    f"quaternion: (x, y, z, w) must have unit norm, got |q| = {norm:.6g}"
                )

    def rotvec_of(self) -> torch.Tensor:
        """φ* = log R* on the principal branch |φ*| <= π, (3,) float64 [rad]."""
        if self.rpy is not None:
            rot = from_rpy(self.rpy)
        elif self.quaternion is not None:
            rot = from_quaternion(self.quaternion)
        else:
            rot = exp(torch.tensor(self.rotvec, dtype=torch.float64))
        return log(rot)


__all__ = [
    "OrientationConfig",
    "angle",
    "angle_between",
    "exp",
    "exp_and_right_jacobian",
    "from_quaternion",
    "from_rpy",
    "hat",
    "left_jacobian",
    "left_jacobian_inverse",
    "log",
    "random",
    "right_jacobian",
    "right_jacobian_inverse",
    "vee",
]
