"""MuJoCo as an alternative plant: the same URDF compiled into an MjModel, torques applied each step.

Optional (``pip install vanet[mujoco]``). The URDF gets a ``<mujoco><compiler .../></mujoco>``
element so that MuJoCo imports it as written: ``fusestatic="false"`` keeps the fixed links as
bodies of their own (MuJoCo would otherwise merge them, which is the same physics but a different
body list), ``inertiafromgeom="false"`` takes every inertial from the URDF (bodies without one
stay massless), ``balanceinertia="false"`` keeps the tensors as given, ``discardvisual`` drops
meshes. Then armature, joint damping and friction loss are set to zero and joint limits and
contacts are switched off, so that the plant is exactly (27), M θ̈ + h + G = τ, and it is stepped
with MuJoCo's RK4 at a fixed ``timestep``, τ held over each step (``qfrc_applied``) — the way a
controller drives a MuJoCo simulation. ``tests/test_chain_dynamics.py`` checks M and h + G against
:class:`vanet.dynamics.chain_dynamics.ChainDynamics` and a PD-driven trajectory against vanet's own plant.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from vanet.arms.chain import _resolve
from vanet.arms.chain_model import parse_chain_model
from vanet.arms.planar import PlanarArm
from vanet.arms.urdf import planar_urdf
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY
from vanet.errors import ArmError, VanetError

#: τ(t, θ, θ̇) [N m] for (m,) float64 tensors, evaluated at the start of every step.
Torque = Callable[[float, torch.Tensor, torch.Tensor], torch.Tensor]


class MujocoRun(NamedTuple):
    """A sampled MuJoCo run: t (T,) [s], θ (T, m) [rad] and θ̇ (T, m) [rad/s], float64."""

    t: torch.Tensor
    theta: torch.Tensor
    dtheta: torch.Tensor


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        raise VanetError("the MuJoCo plant needs mujoco (pip install 'vanet[mujoco]')") from None
    return mujoco


class MujocoPlant:
    """A URDF chain simulated by MuJoCo, with the joint order of :mod:`vanet.arms.chain_model`.

    Args:
        urdf_text: The URDF.
        gravity: (3,) gravity in the base frame [m/s²].
        timestep: MuJoCo's fixed step [s], > 0.
        name: Where the URDF came from, for messages.
    """

    def __init__(
        self,
        urdf_text: str,
        gravity: Sequence[float] = (0.0, 0.0, -STANDARD_GRAVITY),
        timestep: float = 1e-3,
        name: str = "urdf",
    ):
        mujoco = _mujoco()
        if not timestep > 0:
            raise ArmError(f"timestep must be > 0 [s], got {timestep}")
        chain = parse_chain_model(urdf_text, name)
        robot = ET.fromstring(urdf_text)
        compiler = ET.Element("mujoco")
        ET.SubElement(
            compiler,
            "compiler",
            discardvisual="true",
            fusestatic="false",
            inertiafromgeom="false",
            balanceinertia="false",
        )
        robot.insert(0, compiler)
        try:
            model = mujoco.MjModel.from_xml_string(ET.tostring(robot, encoding="unicode"))
        except ValueError as exc:
            raise ArmError(f"{name}: MuJoCo cannot compile it ({exc})") from None
        joints = tuple(model.joint(i).name for i in range(model.njnt))
        if joints != chain.joints or model.nq != model.nv:
            raise ArmError(f"{name}: MuJoCo's joints {joints} are not the chain's {chain.joints}")
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        model.opt.timestep = float(timestep)
        model.opt.gravity[:] = [float(g) for g in gravity]
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        model.dof_armature[:] = 0.0
        model.dof_damping[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        self.model, self.data, self._mujoco = model, mujoco.MjData(model), mujoco
        self.timestep = float(timestep)

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        gravity: Sequence[float] = (0.0, 0.0, -STANDARD_GRAVITY),
        timestep: float = 1e-3,
        base: Path | None = None,
    ) -> MujocoPlant:
        """The plant of a URDF file (path, relative to ``base``, or a bundled asset's name)."""
        path = _resolve(urdf, base)
        return cls(path.read_text(), gravity, timestep, str(path))

    @classmethod
    def planar(cls, arm: PlanarArm, gravity: float = 0.0, timestep: float = 1e-3) -> MujocoPlant:
        """A planar arm's plant (:func:`~vanet.arms.urdf.planar_urdf`), gravity g along −y."""
        return cls(planar_urdf(arm.links, arm.name), (0.0, -gravity, 0.0), timestep, arm.name)

    @property
    def n_joints(self) -> int:
        """m, the number of joints."""
        return int(self.model.nv)

    def terms(self, theta: torch.Tensor, dtheta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """MuJoCo's M(θ) (m, m) and h + G (m,) (``qfrc_bias``) at one state, float64."""
        mujoco, data = self._mujoco, self.data
        data.qpos[:], data.qvel[:] = theta.double().numpy(), dtheta.double().numpy()
        mujoco.mj_forward(self.model, data)
        mass = np.zeros((self.n_joints, self.n_joints))
        mujoco.mj_fullM(self.model, data, mass)
        return torch.from_numpy(mass), torch.from_numpy(data.qfrc_bias.copy())

    def simulate(
        self, theta0: torch.Tensor, dtheta0: torch.Tensor, torque: Torque, t_final: float
    ) -> MujocoRun:
        """Run from (θ(0), θ̇(0)) for ``t_final`` [s], τ = torque(t, θ, θ̇) held over each step."""
        mujoco, data = self._mujoco, self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[:], data.qvel[:] = theta0.double().numpy(), dtheta0.double().numpy()
        steps = round(t_final / self.timestep)
        theta, dtheta = [data.qpos.copy()], [data.qvel.copy()]
        for k in range(steps):
            tau = torque(
                k * self.timestep, torch.from_numpy(theta[-1]), torch.from_numpy(dtheta[-1])
            )
            data.qfrc_applied[:] = tau.double().numpy()
            mujoco.mj_step(self.model, data)
            theta.append(data.qpos.copy())
            dtheta.append(data.qvel.copy())
        t = torch.arange(steps + 1, dtype=torch.float64) * self.timestep
        return MujocoRun(t, torch.from_numpy(np.stack(theta)), torch.from_numpy(np.stack(dtheta)))
