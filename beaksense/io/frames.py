"""The beak's coordinate frames: the transforms of ``/tf_static`` and ``/tf``, and its URDF.

One kinematic tree, used by the MCAP writer (:mod:`beaksense.io.mcap_writer`), the live view
(:mod:`beaksense.io.foxglove`) and the URDF of ``ros2/beaksense_description``:

======================  ==================  ================================================
frame                   parent              transform
======================  ==================  ================================================
``lower_mandible``      ``base_link``       fixed, identity (replace it by your mount)
``beak_base``           ``lower_mandible``  joint ``beak_opening``: rotation θm about −y
``gauge1``, ``gauge2``  ``beak_base``       fixed, (x1, 0, 0) and (x2, 0, 0)
``beak_tip``            ``beak_base``       fixed, (L, 0, 0): the free end
======================  ==================  ================================================

``beak_base`` is the clamp of the flexible upper mandible on the motor hub (x along the
undeflected beam, z up; ``docs/formats.md``). The motor turns it relative to the rigid
lower mandible by the opening angle θm (the encoder's, JointState ``beak_opening``) about
the hub's axis through the clamp, along −y: a positive θm turns the tip up,
x̂ → (cos θm, 0, sin θm), as θm = θu − θl is defined (positive up, smaller as the beak
closes). At θm = 0 the mandibles are parallel and ``beak_base`` coincides with
``lower_mandible``. The lower mandible's attitude θl (JointState ``lower_mandible``, the
IMU's pitch from the horizontal) is the body's pose in the world, which the robot's own
state estimate publishes (world → ``base_link``); it is no joint of this tree.
"""

from __future__ import annotations

import math
import sys
from typing import Any, NamedTuple

from beaksense.config import SensorConfig, load_config

ROOT_FRAME = "base_link"
LOWER_MANDIBLE_FRAME = "lower_mandible"
BEAK_FRAME = "beak_base"
GAUGE_FRAMES: tuple[str, str] = ("gauge1", "gauge2")
TIP_FRAME = "beak_tip"
#: The revolute joint of the motor (θm), as named in ``sensor_msgs/JointState``.
OPENING_JOINT = "beak_opening"
#: The names of ``/beaksense/joint_states``: θm, then θl (the lower mandible's attitude).
JOINT_STATE_NAMES: tuple[str, str] = (OPENING_JOINT, "lower_mandible")
#: The axis of ``beak_opening`` in ``lower_mandible`` (a unit vector): −y, so that a
#: positive opening angle turns the tip up (+z).
OPENING_AXIS: tuple[float, float, float] = (0.0, -1.0, 0.0)
ROBOT_NAME = "beaksense_beak"


class Transform(NamedTuple):
    """A rigid transform: ``child``'s pose in ``parent``; translation [m], unit quaternion
    (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


_IDENTITY = (0.0, 0.0, 0.0, 1.0)
_ORIGIN = (0.0, 0.0, 0.0)


def opening_rotation(theta_m_rad: float) -> tuple[float, float, float, float]:
    """The rotation of ``beak_base`` in ``lower_mandible`` at opening angle θm [rad]: the
    unit quaternion (x, y, z, w) of θm about :data:`OPENING_AXIS`."""
    s = math.sin(0.5 * theta_m_rad)
    ax, ay, az = OPENING_AXIS
    return (ax * s + 0.0, ay * s + 0.0, az * s + 0.0, math.cos(0.5 * theta_m_rad))


def opening_transform(theta_m_rad: float) -> Transform:
    """``lower_mandible`` → ``beak_base`` at opening angle θm [rad] (the ``/tf`` message of a
    sample)."""
    return Transform(LOWER_MANDIBLE_FRAME, BEAK_FRAME, _ORIGIN, opening_rotation(theta_m_rad))


def static_transforms(cfg: Any = None, root: str = ROOT_FRAME) -> list[Transform]:
    """The fixed transforms (``/tf_static``): ``root`` → ``lower_mandible`` and, with a
    configuration, ``beak_base`` → the gauges (x1, x2) and the tip (L) [m]."""
    out = [Transform(root, LOWER_MANDIBLE_FRAME, _ORIGIN, _IDENTITY)]
    if cfg is not None:
        xs = (cfg.gauges.x1_m, cfg.gauges.x2_m, cfg.beam.length_m)
        for name, x in zip((*GAUGE_FRAMES, TIP_FRAME), xs, strict=True):
            out.append(Transform(BEAK_FRAME, name, (float(x), 0.0, 0.0), _IDENTITY))
    return out


def _num(v: float) -> str:
    return repr(float(v))


def _diameter_m(cfg: Any) -> float:
    """The beam's diameter, or that of the solid circle with its second moment [m]."""
    d = cfg.beam.diameter_m
    return float(d) if d is not None else (64.0 * cfg.beam.second_moment / math.pi) ** 0.25


def beak_urdf(cfg: Any) -> str:
    """The URDF of the beak for a configuration: the frames of :func:`static_transforms`,
    the joint ``beak_opening`` with the control range as its limits, and the beam as a
    cylinder of its length, diameter and mass (uniform rod inertia about its centre)."""
    L = float(cfg.beam.length_m)
    d = _diameter_m(cfg)
    r = 0.5 * d
    m = float(cfg.beam.mass)
    x1, x2 = float(cfg.gauges.x1_m), float(cfg.gauges.x2_m)
    ctl = cfg.control
    ax = " ".join(_num(v) for v in OPENING_AXIS)
    i_axial = m * r * r / 2.0
    i_trans = m * (3.0 * r * r + L * L) / 12.0
    source = str(cfg.source).replace("--", "- -")  # no "--" inside an XML comment

    def fixed(parent: str, child: str, x: float) -> str:
        return (
            f'  <joint name="{child}_mount" type="fixed">\n'
            f'    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n'
            f'    <origin xyz="{_num(x)} 0.0 0.0" rpy="0.0 0.0 0.0"/>\n'
            f"  </joint>\n"
            f'  <link name="{child}"/>\n'
        )

    return (
        '<?xml version="1.0"?>\n'
        f"<!-- The beak of beaksense: written by beaksense.io.frames.beak_urdf from {source}.\n"
        "     base_link -> lower_mandible: fixed, identity: replace it by the beak's mount.\n"
        "     lower_mandible -> beak_base: the motor joint beak_opening, angle theta_m (the\n"
        "     encoder's, JointState beak_opening) about -y: a positive angle turns the tip up.\n"
        "     beak_base: the clamp of the flexible upper mandible (x along the beam, z up);\n"
        "     gauge1, gauge2 at x1, x2 and beak_tip at L along x. The lower mandible's\n"
        "     attitude theta_l (JointState lower_mandible) is the body's pose in the world,\n"
        "     no joint of this model. Limits: the controller's command range (min_angle_rad,\n"
        "     open_angle_rad), max_rate_rad_s, and the gauges' full scale range_nm as the\n"
        "     largest moment at the clamp. SI units. -->\n"
        f'<robot name="{ROBOT_NAME}">\n'
        f'  <link name="{ROOT_FRAME}"/>\n'
        f'  <joint name="{LOWER_MANDIBLE_FRAME}_mount" type="fixed">\n'
        f'    <parent link="{ROOT_FRAME}"/>\n'
        f'    <child link="{LOWER_MANDIBLE_FRAME}"/>\n'
        '    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>\n'
        "  </joint>\n"
        f'  <link name="{LOWER_MANDIBLE_FRAME}"/>\n'
        f'  <joint name="{OPENING_JOINT}" type="revolute">\n'
        f'    <parent link="{LOWER_MANDIBLE_FRAME}"/>\n'
        f'    <child link="{BEAK_FRAME}"/>\n'
        '    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>\n'
        f'    <axis xyz="{ax}"/>\n'
        f'    <limit lower="{_num(ctl.min_angle_rad)}" upper="{_num(ctl.open_angle_rad)}" '
        f'effort="{_num(cfg.gauges.range_nm)}" velocity="{_num(ctl.max_rate_rad_s)}"/>\n'
        "  </joint>\n"
        f'  <link name="{BEAK_FRAME}">\n'
        "    <visual>\n"
        f'      <origin xyz="{_num(L / 2)} 0.0 0.0" rpy="0.0 {_num(math.pi / 2)} 0.0"/>\n'
        f'      <geometry><cylinder radius="{_num(r)}" length="{_num(L)}"/></geometry>\n'
        "    </visual>\n"
        "    <inertial>\n"
        f'      <origin xyz="{_num(L / 2)} 0.0 0.0" rpy="0.0 0.0 0.0"/>\n'
        f'      <mass value="{_num(m)}"/>\n'
        f'      <inertia ixx="{_num(i_axial)}" ixy="0.0" ixz="0.0" iyy="{_num(i_trans)}" '
        f'iyz="0.0" izz="{_num(i_trans)}"/>\n'
        "    </inertial>\n"
        "  </link>\n"
        + fixed(BEAK_FRAME, GAUGE_FRAMES[0], x1)
        + fixed(BEAK_FRAME, GAUGE_FRAMES[1], x2)
        + fixed(BEAK_FRAME, TIP_FRAME, L)
        + "</robot>\n"
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m beaksense.io.frames [CONFIG.toml]``: print the URDF of a configuration
    (the prototype's without one)."""

    args = sys.argv[1:] if argv is None else argv
    cfg = load_config(args[0]) if args else SensorConfig()
    sys.stdout.write(beak_urdf(cfg))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
