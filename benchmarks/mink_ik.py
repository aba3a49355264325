"""mink (kevinzakka/mink) on the tasks of ``benchmarks/redundancy.py``: weighted tasks in one QP.

The arm's URDF is compiled by MuJoCo. Two point tasks -- the end-effector's position and the
secondary point's selected world coordinates -- are :class:`mink.Task` subclasses written here
(mink's ``FrameTask`` weights its position error in the moving frame, not in world z), solved
together by ``mink.solve_ik`` (DAQP) under ``mink.ConfigurationLimit``, one step per iteration with
dt = 1 (the step is the configuration displacement), the same step bound and stopping rule as the
other methods' loop (:func:`classic_ik.solve`). Priorities are the tasks' costs: the end-effector's
1, the secondary's ``cost`` (tuned).
"""

from __future__ import annotations

import time
from pathlib import Path

import mink
import mujoco
import numpy as np
import torch
from classic_ik import LoopConfig, Run


class PointTask(mink.Task):
    """World coordinates ``axes`` of a point fixed in a body, driven to ``target``.

    Args:
        body: The MuJoCo body id.
        offset: (3,) the point in the body's frame [m].
        axes: (3,) 0/1 selection of world x, y, z.
        cost: The task's cost (its weight in the QP).
    """

    def __init__(self, body: int, offset: np.ndarray, axes: np.ndarray, cost: float):
        self.axes = np.flatnonzero(axes)
        super().__init__(cost=np.full(len(self.axes), cost), gain=1.0)
        self.body, self.offset = body, offset
        self.target = np.zeros(3)

    def point(self, configuration: mink.Configuration) -> np.ndarray:
        """The point's world position (3,) [m]."""
        d = configuration.data
        return d.xpos[self.body] + d.xmat[self.body].reshape(3, 3) @ self.offset

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """e = (x − x*) on the selected axes (mink drives J dq = −e)."""
        return (self.point(configuration) - self.target)[self.axes]

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """The selected rows of the point's translational Jacobian (k, nv)."""
        m, d = configuration.model, configuration.data
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, None, self.point(configuration), self.body)
        return jacp[self.axes]


def attach(model: mujoco.MjModel, arm, point, theta: torch.Tensor) -> tuple[int, np.ndarray]:
    """The body carrying vanet's ``point`` and the point's offset in it, found at posture θ.

    The point is fixed in the body of the link it lies on; the offset is read from vanet's
    kinematics at θ and checked at a second posture (to 1e-9 m).
    """
    data = mujoco.MjData(model)
    names = [model.body(i).name for i in range(model.nbody)]
    body = names.index(f"link{point.link}")

    def where(th: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:] = th.numpy()
        mujoco.mj_kinematics(model, data)
        x = arm.points(th[None], [point])[0, 0].numpy()
        x = np.concatenate((x, [0.0])) if x.shape[0] == 2 else x
        return x, data.xmat[body].reshape(3, 3).T @ (x - data.xpos[body])

    _, offset = where(theta)
    _, again = where(0.5 * theta + 0.3)
    if not np.allclose(offset, again, atol=1e-9):
        raise RuntimeError(f"mink: {point} is not fixed in body {names[body]}")
    return body, offset


def solve(
    urdf: Path, arm, points, axes, theta0, goals, cost: float, damping: float, loop: LoopConfig
) -> Run:
    """mink from each θ(0) (B, m) to each goal (B, l1), holding the secondary point's start.

    Args:
        urdf: The arm's URDF.
        arm: vanet's model of the same arm (to place the points).
        points: (secondary, end-effector) :class:`~vanet.arms.virtual.VirtualPoint`.
        axes: (3,) world axes of the secondary point that are held (0/1).
        theta0: (B, m) starts [rad]; goals: (B, l1) [m] (l1 = 2 in the plane: z stays 0).
        cost: The secondary task's cost (the end-effector's is 1).
        damping: ``solve_ik``'s damping (Levenberg-Marquardt regulariser).
        loop: The step bound and stopping rule of the other methods.
    """
    model = mujoco.MjModel.from_xml_path(str(urdf))
    start = time.process_time()
    (sb, so), (eb, eo) = (attach(model, arm, p, theta0[0]) for p in points)
    paths = []
    it_max = 0
    for th0, goal in zip(theta0, goals):
        config = mink.Configuration(model, th0.numpy().copy())
        hold = PointTask(sb, so, np.asarray(axes), cost)
        ee = PointTask(eb, eo, np.ones(3), 1.0)
        hold.target = hold.point(config).copy()
        g = goal.numpy()
        ee.target = np.concatenate((g, [0.0])) if g.shape[0] == 2 else g
        limits = [mink.ConfigurationLimit(model, gain=1.0)]
        rows = [th0.numpy().copy()]
        for it in range(1, loop.max_iterations + 1):
            err = np.linalg.norm(ee.compute_error(config))
            reach = ee.target.copy()
            if err > loop.reach:  # the same clamp of the primary error as the other methods
                x = ee.point(config)
                ee.target = x + (reach - x) * loop.reach / err
            dq = mink.solve_ik(config, [ee, hold], 1.0, "daqp", damping, limits=limits)
            ee.target = reach
            big = np.abs(dq).max()
            if big > loop.step:
                dq = dq * loop.step / big
            config.update(config.q + dq)
            rows.append(config.q.copy())
            it_max = max(it_max, it)
            if err <= loop.tol and big <= loop.settle:
                break
        paths.append(np.stack(rows))
    length = max(len(p) for p in paths)
    padded = [np.concatenate((p, np.repeat(p[-1:], length - len(p), 0))) for p in paths]
    return Run(torch.from_numpy(np.stack(padded)), time.process_time() - start, it_max)
