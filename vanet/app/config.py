"""Strict YAML configs parsed into frozen dataclasses.

Every config file is a mapping checked against a dataclass schema: unknown keys, missing keys, wrong
types and invalid values are refused with one line naming the file, the key and the reason
(:class:`~vanet.errors.ConfigError`). Floats may be written as expressions of ``pi`` (``pi/6``,
``-pi``). Where the values come from — YAML read strictly, included files, ``key=value`` overrides
(``key.sub=value``, the value read as YAML), and paths relative to the file that gives them — is
:mod:`vanet.app.config_sources`.

The shared sections live here (:class:`ArmConfig`, :class:`PointConfig`, :class:`SceneConfig`); each
command's run (:mod:`vanet.app.recipes`) defines its own top-level schema from them. A section converts;
the domain object it describes checks its own arguments, and :func:`built` reports the object's
:class:`~vanet.errors.ArgumentError` under the section's key.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar, Union

import torch

from vanet.app.config_sources import PathKey, apply_overrides, included, read_yaml
from vanet.arms.link import Link
from vanet.arms.planar import PlanarArm
from vanet.arms.virtual import VirtualArmSet, VirtualPoint
from vanet.errors import ArgumentError, ArmError, ConfigError, ParameterError
from vanet.io import dump_yaml, to_dict  # noqa: F401 - the resolved config as data and YAML
from vanet.limits import MAX_MAGNITUDE

T = TypeVar("T")
_PI_EXPR = re.compile(r"^[-+*/ ().0-9e]*(pi)?[-+*/ ().0-9e]*$")
#: Integers in configs are counts, seeds and indices: they must fit in a signed 64-bit integer.
_INT_BOUND = 2**63
#: What a run name may be: it names the directory ``runs/<name>/``.
_NAME = re.compile(r"[^/\\\x00-\x1f.][^/\\\x00-\x1f]*")

# ----------------------------------------------------------------------------------------------
# Generic strict conversion


def _float(value: Any, key: str) -> float:
    """A finite float from a YAML number, a numeric string or an expression of ``pi``.

    NaN and ±inf are refused: no config value of vanet means "unbounded" or "undefined". So are
    magnitudes above :data:`MAX_MAGNITUDE`, whose squares and products overflow to inf.
    """
    number = _number(value, key)
    if not math.isfinite(number):
        raise ValueError(f"{key}: must be a finite number, got {value!r}")
    if abs(number) > MAX_MAGNITUDE:
        raise ValueError(f"{key}: {number:g} is out of range (|x| <= {MAX_MAGNITUDE:g})")
    return number


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            raise ValueError(f"{key}: {value} is too large for a float") from None
    if isinstance(value, str):
        try:
            return float(value)  # YAML 1.1 reads 1e-2 (no dot) as a string
        except ValueError:
            pass
    if isinstance(value, str) and "pi" in value and "**" not in value and _PI_EXPR.match(value):
        try:
            return float(eval(value, {"__builtins__": {}}, {"pi": math.pi}))  # noqa: S307
        except Exception as exc:  # noqa: BLE001 - any failure is a bad expression
            raise ValueError(f"{key}: cannot read {value!r} as a number") from exc
    raise ValueError(f"{key}: expected a number, got {value!r}")


def _tag(tp: Any) -> str | None:
    """The value of a dataclass's ``type: Literal[...]`` field, if it has one."""
    if not dataclasses.is_dataclass(tp):
        return None
    hint = typing.get_type_hints(tp).get("type")
    if typing.get_origin(hint) is Literal and len(typing.get_args(hint)) == 1:
        return typing.get_args(hint)[0]
    return None


def _convert(tp: Any, value: Any, key: str, base: Path | None) -> Any:
    """Convert YAML ``value`` to type ``tp`` or raise ValueError naming ``key``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        tagged = {_tag(a): a for a in others if _tag(a) is not None}
        if tagged and len(tagged) == len(others):  # a union chosen by its ``type`` key
            kind = value.get("type") if isinstance(value, Mapping) else None
            if not isinstance(kind, str) or kind not in tagged:
                raise ValueError(
                    f"{key}.type: must be one of {', '.join(map(repr, tagged))}, got {kind!r}"
                )
            return _convert(tagged[kind], value, key, base)
        errors = []
        for a in others:
            try:
                return _convert(a, value, key, base)
            except ValueError as exc:
                errors.append(str(exc))
        raise ValueError(errors[0] if len(errors) == 1 else f"{key}: invalid value {value!r}")
    if origin is Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ValueError(f"{key}: must be one of {choices}, got {value!r}")
        return args[args.index(value)]  # the schema's own value (not a Located string)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, value, key, base)
    if tp is float:
        return _float(value, key)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{key}: expected an integer, got {value!r}")
        if not -_INT_BOUND <= value < _INT_BOUND:
            raise ValueError(f"{key}: {value} is out of range (|n| < 2^63)")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{key}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{key}: expected a string, got {value!r}")
        return str(value)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{key}: expected a list, got {value!r}")
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise ValueError(f"{key}: expected {len(args)} items, got {len(value)}")
            return tuple(
                _convert(a, v, f"{key}[{i}]", base) for i, (a, v) in enumerate(zip(args, value))
            )
        item = args[0] if args else Any
        return tuple(_convert(item, v, f"{key}[{i}]", base) for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{key}: expected a mapping, got {value!r}")
        kt, vt = args if args else (str, Any)
        return {
            _convert(kt, k, key, base): _convert(vt, v, f"{key}.{k}", base)
            for k, v in value.items()
        }
    raise TypeError(f"unsupported config type {tp!r} at {key}")


def _build(cls: type[T], value: Any, key: str, base: Path | None) -> T:
    """Build dataclass ``cls`` from a mapping (or an included YAML file's mapping)."""
    if isinstance(value, str) and hasattr(cls, "from_string"):
        value = cls.from_string(value, key)  # type: ignore[attr-defined]
    elif (path := included(value, base)) is not None:
        if not path.is_file():
            where = getattr(value, "base", base)
            raise ValueError(f"{key}: included file {value!r} not found (looked in {where})")
        value, base = read_yaml(path), path.parent  # its paths are relative to it
    if not isinstance(value, Mapping):
        raise ValueError(f"{key or 'config'}: expected a mapping, got {value!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    prefix = f"{key}." if key else ""
    for k in value:
        if k not in fields:
            raise ValueError(f"{prefix}{k}: unknown key (expected one of: {', '.join(fields)})")
    kwargs = {}
    paths: dict[str, PathKey] = getattr(cls, "PATHS", {})
    for name, f in fields.items():
        if name in value:
            item = value[name]
            if name in paths and isinstance(item, str):
                item = paths[name].resolve(item, f"{prefix}{name}", base)
            kwargs[name] = _convert(hints[name], item, f"{prefix}{name}", base)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ValueError(f"{prefix}{name}: missing required key")
    try:
        obj = cls(**kwargs)
        check = getattr(obj, "check", None)
        if check is not None:
            check()
    except ArmError as exc:  # an arm's own message names its part: "key: message"
        raise ValueError(f"{key or 'config'}: {exc}") from exc
    except ArgumentError as exc:
        field = re.split(r"[.\[]", exc.argument, maxsplit=1)[0]
        if field in fields:  # the record names its field: "key.field[.sub]: reason"
            raise ValueError(f"{prefix}{exc.argument}: {exc.reason}") from exc
        raise ValueError(f"{key or 'config'}: {exc}") from exc
    except ValueError as exc:
        raise ValueError(f"{key or 'config'}: {exc}") from exc
    return obj


def load_config(path: str | Path, cls: type[T], overrides: Iterable[str] = ()) -> T:
    """Read ``path`` and build the frozen dataclass ``cls``; raise ConfigError on any problem."""
    path = Path(path)
    data = read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    data = apply_overrides(data, overrides, path.parent)
    data.setdefault("name", path.stem)
    return parse_config(data, cls, source=str(path), base=path.parent)


def parse_config(
    data: Mapping, cls: type[T], source: str = "<config>", base: Path | None = None
) -> T:
    """Build ``cls`` from an in-memory mapping, with errors naming ``source``."""
    name = data.get("name")
    if isinstance(name, str) and not (_NAME.fullmatch(name) and len(name.encode()) <= 200):
        raise ConfigError(
            f"{source}: name: {name!r} must be a plain directory name of at most 200 "
            "bytes (no '/', '\\', control characters or leading '.'): it names runs/<name>/"
        )
    try:
        return _build(cls, dict(data), "", base)
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


# ----------------------------------------------------------------------------------------------
# Shared sections


def built(factory: Callable[..., T], *args: Any, key: str = "", **kwargs: Any) -> T:
    """``factory(*args, **kwargs)``: a domain object, which checks its own arguments.

    Its :class:`~vanet.errors.ArgumentError` is read as ``<key>.<argument>: <reason>`` (a
    ValueError, which the schema's parser prefixes with the section's key and the file).
    """
    try:
        return factory(*args, **kwargs)
    except ArgumentError as exc:
        where = f"{key}.{exc.argument}" if key else exc.argument
        raise ParameterError(f"{where}: {exc.reason}") from exc


def _link_default(name: str) -> Any:
    """The default of :class:`~vanet.arms.Link`'s argument ``name``."""
    return next(f.default for f in dataclasses.fields(Link) if f.name == name)


@dataclasses.dataclass(frozen=True)
class LinkConfig:
    """One link: length [m], mass [kg], centre of mass [m], inertia [kg m^2], limits [rad]."""

    length: float
    mass: float = _link_default("mass")  # the library's defaults, not a copy of them
    com: float | None = _link_default("com")
    inertia: float | None = _link_default("inertia")
    limits: tuple[float, float] = _link_default("limits")

    def check(self) -> None:
        """The :class:`~vanet.arms.Link` checks its parameters."""
        built(self.to_link)

    def to_link(self) -> Link:
        """The :class:`~vanet.arms.Link` this section describes."""
        return Link(self.length, self.mass, self.com, self.inertia, self.limits)


@dataclasses.dataclass(frozen=True)
class ArmConfig:
    """The actual arm.

    Attributes:
        links: The links from the base outwards (planar arms; optional for a spatial URDF).
        name: The arm's name.
        backend: ``analytic`` (eqs. (20)-(23)) or ``urdf`` (pytorch-kinematics on ``urdf``).
        urdf: URDF file of the chain: a path, or the name of a URDF bundled in ``vanet/assets``;
            required by the ``urdf`` backend.
        end: The URDF frame that ends the chain (default ``end_effector``).
        orientation: Task coordinates include the link angle (l = 3) instead of position only.
    """

    #: ``urdf`` names a file relative to the config that gives it, or a bundled URDF.
    PATHS: ClassVar[dict[str, PathKey]] = {"urdf": PathKey(bundled=True)}

    links: tuple[LinkConfig, ...] = ()
    name: str = "arm"
    backend: Literal["analytic", "urdf"] = "analytic"
    urdf: str | None = None
    end: str | None = None
    orientation: bool = False

    def check(self) -> None:
        """Refuse an empty planar chain and the URDF backend without a URDF."""
        if self.backend == "analytic" and not self.links:
            raise ParameterError("links: an analytic arm needs at least one link")
        if self.backend == "urdf" and self.urdf is None:
            raise ParameterError("urdf: the urdf backend needs a URDF file")
        if self.backend == "urdf":
            self.build()  # a missing or broken URDF is a config error

    @functools.cached_property
    def _model(self):
        links = [lk.to_link() for lk in self.links]
        if self.backend == "analytic":
            return PlanarArm(links, orientation=self.orientation, name=self.name)
        from vanet.arms.chain import ChainArm  # deferred: pytorch-kinematics is slow to import

        return ChainArm.from_urdf(
            self.urdf, end=self.end, links=links or None, orientation=self.orientation
        )

    def build(self):
        """The kinematic model: a :class:`PlanarArm` or, with ``backend: urdf``, a ChainArm."""
        return self._model

    @property
    def n_joints(self) -> int:
        """m, the number of joints."""
        return len(self.links) if self.links else self.build().n_joints

    def joint_limits(self) -> list[tuple[float, float]]:
        """(θ_min, θ_max) per joint [rad]."""
        if self.links:
            return [lk.limits for lk in self.links]
        return [tuple(row) for row in self.build().limits().tolist()]


@dataclasses.dataclass(frozen=True)
class PointConfig:
    """A virtual end-point: ``{joint: j}``, ``{link: k, at: a}``, ``{midpoint: k}`` or ``end-effector``.

    In YAML the string ``end-effector`` (or ``end``) stands for the end of the last link.
    """

    link: int | None = None
    at: float = 1.0
    joint: int | None = None
    midpoint: int | None = None

    @classmethod
    def from_string(cls, value: str, key: str) -> dict:
        """Read ``end-effector`` / ``end``."""
        if value in ("end-effector", "end"):
            return {"link": -1}
        raise ParameterError(
            f"{key}: unknown point {value!r} (use end-effector, {{joint: j}}, ...)"
        )

    def check(self) -> None:
        """Exactly one of link, joint and midpoint."""
        given = [k for k in ("link", "joint", "midpoint") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ParameterError("give exactly one of link, joint, midpoint")
        if self.joint is not None and self.joint < 2:
            raise ParameterError(f"joint: must be >= 2 (joint 1 is at the base), got {self.joint}")
        if self.link is not None and self.link != -1 and self.link < 1:
            raise ParameterError(f"link: must be >= 1, got {self.link}")
        if self.midpoint is not None and self.midpoint < 1:
            raise ParameterError(f"midpoint: must be >= 1, got {self.midpoint}")
        if not 0 < self.at <= 1:
            raise ParameterError(f"at: must be in (0, 1], got {self.at}")

    def to_point(self, n_links: int) -> VirtualPoint:
        """The :class:`VirtualPoint` on an ``n_links``-link chain."""
        if self.joint is not None:
            return VirtualPoint.joint(self.joint)
        if self.midpoint is not None:
            return VirtualPoint.midpoint(self.midpoint)
        link = n_links if self.link is None or self.link == -1 else self.link
        return VirtualPoint(int(link), self.at)


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """What every run shares: the arm, the virtual end-points and the initial posture.

    Attributes:
        name: Run name (default: the config file's stem); outputs go to ``runs/<name>/``.
        arm: The arm, inline or as an included YAML file.
        points: The virtual end-points, one per subsystem; the actual end-effector is usually last.
        theta0: Initial posture θ(0) [rad], within the joint limits.
    """

    name: str
    arm: ArmConfig
    points: tuple[PointConfig, ...] = (PointConfig(link=-1),)
    theta0: tuple[float, ...] | None = None

    def check(self) -> None:
        """Cross-checks: points on the chain, θ(0) of the right length and within the limits."""
        check_scene(self)

    def build_arm(self):
        """The kinematic model of :attr:`arm`."""
        return self.arm.build()

    def virtual_points(self) -> tuple[VirtualPoint, ...]:
        """The virtual end-points as :class:`VirtualPoint` objects."""
        return tuple(p.to_point(self.arm.n_joints) for p in self.points)

    def virtual_arm_set(self) -> VirtualArmSet:
        """The :class:`VirtualArmSet` of the scene."""
        return VirtualArmSet(self.build_arm(), self.virtual_points())

    def initial_posture(self) -> torch.Tensor:
        """θ(0) as a (m,) float64 tensor (zeros clipped into the limits if not given)."""
        if self.theta0 is not None:
            return torch.tensor(self.theta0, dtype=torch.float64)
        lims = torch.tensor(self.arm.joint_limits(), dtype=torch.float64)
        return torch.zeros(self.arm.n_joints, dtype=torch.float64).clamp(lims[:, 0], lims[:, 1])


def check_scene(cfg: Any) -> None:
    """Validate the fields a scene shares (used by every top-level schema with arm/points/theta0)."""
    m = cfg.arm.n_joints
    if not cfg.points:
        raise ParameterError("points: give at least one virtual end-point (one per subsystem)")
    for i, p in enumerate(cfg.points):
        try:
            vp = p.to_point(m)
        except ArmError as exc:
            raise ParameterError(f"points[{i}]: {exc}") from exc
        if p.joint is not None and p.joint > m:
            raise ParameterError(
                f"points[{i}]: joint {p.joint} is outside the {m}-link chain "
                f"(joints 2..{m}; the tip is end-effector)"
            )
        if vp.link > m:
            raise ParameterError(f"points[{i}]: link {vp.link} is outside the {m}-link chain")
    theta0 = getattr(cfg, "theta0", None)
    if theta0 is not None:
        if len(theta0) != m:
            raise ParameterError(f"theta0: expected {m} joint angles, got {len(theta0)}")
        for j, (t, (lo, hi)) in enumerate(zip(theta0, cfg.arm.joint_limits())):
            if not lo <= t <= hi:
                raise ParameterError(
                    f"theta0[{j}]: {t:g} rad is outside joint {j + 1}'s limits [{lo:g}, {hi:g}]"
                )
