"""The beak's URDF and the transforms of the MCAP files, checked against each other.

The URDF of ``ros2/beaksense_description`` is read with ``xml.etree``; MCAP files are read
with ``rosbags`` (types from the file only) and the rotations decoded with SciPy's
``Rotation``. The angle of each ``/tf`` transform about the URDF's joint axis must be the
motor angle of the recording that was written (its own ``theta_m`` column), the fixed
frames must sit where the URDF puts them, and the joint must carry the name that
``/beaksense/joint_states`` gives θm.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.io import mcap_io
from beaksense.io.frames import beak_urdf
from beaksense.synthetic import synthetic_grasp
from tests.test_ros_conventions import (
    check_tf_follows_theta_m,
    read_with_rosbags,
    urdf_joint,
)

pytest.importorskip("rosbags")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "ros2" / "beaksense_description"
URDF = PKG / "urdf" / "beak.urdf"


def _fixed_origins(root: ET.Element) -> dict[tuple[str, str], list[float]]:
    """(parent, child) -> origin xyz of each fixed joint, with identity rpy."""
    out = {}
    for j in root.iter("joint"):
        if j.get("type") == "fixed":
            origin = j.find("origin")
            assert [float(v) for v in origin.get("rpy").split()] == [0.0, 0.0, 0.0]
            key = (j.find("parent").get("link"), j.find("child").get("link"))
            out[key] = [float(v) for v in origin.get("xyz").split()]
    return out


def test_urdf_parses_and_names_the_joint_that_joint_state_publishes(tmp_path: Path) -> None:
    cfg = SensorConfig()
    root = ET.parse(URDF).getroot()
    assert root.tag == "robot"
    links = {link.get("name") for link in root.iter("link")}
    assert links == {"base_link", "lower_mandible", "beak_base", "gauge1", "gauge2", "beak_tip"}
    # one tree: every link but the root is the child of exactly one joint
    children = [j.find("child").get("link") for j in root.iter("joint")]
    assert sorted(children) == sorted(links - {"base_link"})
    joint = urdf_joint(URDF)
    assert (joint["parent"], joint["child"]) == ("lower_mandible", "beak_base")
    assert np.linalg.norm(joint["axis"]) == 1.0
    # the name JointState gives θm, read from a written file
    path = tmp_path / "g.mcap"
    rec = synthetic_grasp(cfg, 0.2, seed=1).recording
    mcap_io.write_mcap(rec, path, cfg)
    (_, js), *_ = read_with_rosbags(path)["/beaksense/joint_states"]
    assert js.name[0] == joint["name"] == "beak_opening"
    assert js.position[0] == rec.theta_m[0]
    # the gauges at x1, x2 and the tip at L, on the beam's axis
    fixed = _fixed_origins(root)
    assert fixed[("beak_base", "gauge1")] == [cfg.gauges.x1_m, 0.0, 0.0]
    assert fixed[("beak_base", "gauge2")] == [cfg.gauges.x2_m, 0.0, 0.0]
    assert fixed[("beak_base", "beak_tip")] == [cfg.length_m, 0.0, 0.0]
    cyl = root.find("link[@name='beak_base']/visual/geometry/cylinder")
    assert float(cyl.get("length")) == cfg.length_m
    assert float(cyl.get("radius")) == cfg.beam.diameter_m / 2
    limit = root.find("joint[@name='beak_opening']/limit")
    assert float(limit.get("lower")) == cfg.control.min_angle_rad
    assert float(limit.get("upper")) == cfg.control.open_angle_rad
    # the committed file is the generator's output for the prototype
    assert URDF.read_text(encoding="utf-8") == beak_urdf(cfg)
    pkg = ET.parse(PKG / "package.xml").getroot()
    assert pkg.get("format") == "3" and pkg.findtext("name") == "beaksense_description"


def test_tf_has_the_recorded_motor_angle_of_each_sample(tmp_path: Path) -> None:
    """/tf in a written MCAP: per sample, the rotation about the URDF's joint axis is the
    recording's own θm; the tip then points along (cos θm, 0, sin θm) of lower_mandible."""
    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, 0.2, seed=1).recording
    theta = rec.theta_m.copy()
    theta[::7] = np.linspace(-0.5, 0.52, theta[::7].size)  # a sweep over the joint's range
    theta[5] = math.nan  # no angle: no transform
    rec = dataclasses.replace(rec, theta_m=theta)
    path = tmp_path / "g.mcap"
    mcap_io.write_mcap(rec, path, cfg)
    msgs = read_with_rosbags(path)
    assert len(msgs["/tf"]) == len(rec) - 1
    assert check_tf_follows_theta_m(msgs) == len(rec) - 1
    axis = np.array(urdf_joint(URDF)["axis"])
    finite = np.isfinite(theta)
    got = []
    tips = []
    for _, m in msgs["/tf"]:
        q = m.transforms[0].transform.rotation
        r = Rotation.from_quat([q.x, q.y, q.z, q.w])
        got.append(float(r.as_rotvec() @ axis))
        tips.append(r.apply([cfg.length_m, 0.0, 0.0]))
    np.testing.assert_allclose(got, theta[finite], rtol=0, atol=1e-14)
    th = theta[finite]
    expect = cfg.length_m * np.column_stack([np.cos(th), np.zeros_like(th), np.sin(th)])
    np.testing.assert_allclose(tips, expect, rtol=0, atol=1e-15)
    assert np.ptp(got) > 1.0  # the sweep reached both ends


def test_tf_static_is_the_urdf_fixed_frames_of_the_files_configuration(tmp_path: Path) -> None:
    cfg = SensorConfig().with_values(beam__length_m=0.25, gauges__x2_m=0.06, beam__mass_kg=0.0045)
    root = ET.fromstring(beak_urdf(cfg))
    fixed = _fixed_origins(root)
    path = tmp_path / "g.mcap"
    rec = synthetic_grasp(SensorConfig(), 0.2, seed=1).recording
    mcap_io.write_mcap(rec, path, cfg)
    ((_, tf),) = read_with_rosbags(path)["/tf_static"]
    got = {}
    for tr in tf.transforms:
        q = tr.transform.rotation
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
        t = tr.transform.translation
        got[(tr.header.frame_id, tr.child_frame_id)] = [t.x, t.y, t.z]
    assert got == fixed
    assert fixed[("beak_base", "beak_tip")] == [0.25, 0.0, 0.0]
    assert fixed[("beak_base", "gauge2")] == [0.06, 0.0, 0.0]
