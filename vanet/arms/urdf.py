"""URDF text for planar arms, written from per-link parameters (Tables I and II)."""

from __future__ import annotations

from collections.abc import Sequence

from vanet.arms.link import Link


def planar_urdf(links: Sequence[Link], name: str = "planar_arm") -> str:
    """A URDF of a planar arm whose revolute joints turn about z and whose links lie along x.

    Joint k sits at the distal end of link k-1 (joint 1 at the base origin); a fixed joint puts the
    frame ``end_effector`` at the tip of the last link. Each link carries its mass, centre of mass
    and inertia about z (the other diagonal entries are given the same value, which planar motion
    never uses).

    Args:
        links: The links from the base outwards.
        name: The robot's name.

    Returns:
        The URDF as a string.
    """
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base"/>']
    parent, offset = "base", 0.0
    for k, lk in enumerate(links, start=1):
        lo, hi = lk.limits
        out += [
            f'  <link name="link{k}">',
            "    <inertial>",
            f'      <origin xyz="{lk.com!r} 0 0" rpy="0 0 0"/>',
            f'      <mass value="{lk.mass!r}"/>',
            f'      <inertia ixx="{lk.inertia!r}" ixy="0" ixz="0" iyy="{lk.inertia!r}" iyz="0" '
            f'izz="{lk.inertia!r}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="joint{k}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{k}"/>',
            f'    <origin xyz="{offset!r} 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{lo!r}" upper="{hi!r}" effort="100" velocity="10"/>',
            "  </joint>",
        ]
        parent, offset = f"link{k}", lk.length
    out += [
        '  <link name="end_effector"/>',
        '  <joint name="end_effector_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="end_effector"/>',
        f'    <origin xyz="{offset!r} 0 0" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(out)
