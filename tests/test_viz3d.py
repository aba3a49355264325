"""3-D pictures: a stick figure of the iiwa14 among obstacles with a pose goal, and its GIF."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from PIL import Image

from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.planning.obstacles import Box3D, Capsule3D, Circle, Sphere
from vanet.viz.spatial_plots import animation_3d, stick_figure_3d

SCENE = (
    Sphere((0.5, 0.2, 0.6), 0.1),
    Capsule3D((0.4, -0.4, 0.0), (0.4, -0.4, 0.8), 0.04),
    Box3D((0.6, 0.0, 0.2), (0.15, 0.3, 0.02), rpy=(0.0, 0.0, 0.3)),
)


@pytest.fixture(scope="module")
def motion():
    """The iiwa's joints along a straight joint-space motion, (T, 8, 3), and the flange's pose."""
    arm = ChainArm.from_urdf("iiwa14.urdf", planar=False)
    start = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=torch.float64)
    stop = torch.tensor([0.6, 0.9, -0.4, -1.1, 0.7, 1.0, -0.5], dtype=torch.float64)
    theta = start + torch.linspace(0, 1, 12, dtype=torch.float64)[:, None] * (stop - start)
    pos, rot = arm.frames(theta[-1:], [VirtualPoint(7)])
    return arm.joint_positions(theta), pos[0, 0], rot[0, 0]


def test_stick_figure_3d_writes_a_png(motion, tmp_path):
    joints, goal, frame = motion
    out = tmp_path / "iiwa.png"
    fig = stick_figure_3d(joints, SCENE, goals=goal, goal_rotations=frame, title="iiwa14", path=out)
    with Image.open(out) as img:
        assert img.format == "PNG" and min(img.size) > 100
    ax = fig.axes[0]
    (final,) = [np.stack(ln.get_data_3d(), -1) for ln in ax.lines if ln.get_marker() == "o"]
    np.testing.assert_allclose(final, joints[-1].numpy(), rtol=0, atol=1e-12)  # the final posture
    for (lo, hi), c in zip((ax.get_xlim(), ax.get_ylim(), ax.get_zlim()), joints.reshape(-1, 3).T):
        assert lo <= float(c.min()) and float(c.max()) <= hi  # everything in view
    plt.close(fig)


def test_animation_3d_writes_a_gif(motion, tmp_path):
    joints, goal, _ = motion
    out = tmp_path / "iiwa.gif"
    animation_3d(joints, out, SCENE, goals=goal, frames=3)
    with Image.open(out) as img:
        assert img.format == "GIF" and img.n_frames == 3


def test_planar_obstacles_are_refused(motion):
    with pytest.raises(TypeError, match="cannot draw a Circle in 3-D"):
        stick_figure_3d(motion[0], [Circle((0.0, 0.0), 0.1)])
    plt.close("all")
