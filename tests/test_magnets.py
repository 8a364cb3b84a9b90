"""Magnetic connectors: latch when aligned, not when misaligned or from behind; finite strength."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bt_assembly.sim.magnets import MagnetConfig, MagnetSystem

SCENE = """
<mujoco>
  <option timestep="0.002" cone="elliptic" impratio="10" gravity="0 0 0"/>
  <worldbody>
    <body name="black" pos="0 0 0.1">
      <freejoint/>
      <geom type="box" size="0.075 0.02 0.02" mass="0.1" contype="0" conaffinity="0"/>
      <site name="black_conn_a" pos="0.075 0 0"/>
      <site name="black_conn_b" pos="-0.075 0 0" euler="0 0 180"/>
    </body>
    <body name="blue" pos="{x} {y} 0.1" euler="0 0 {yaw}">
      <freejoint/>
      <geom type="box" size="0.075 0.02 0.02" mass="0.1" contype="0" conaffinity="0"/>
      <site name="blue_conn_a" pos="0.075 0 0"/>
      <site name="blue_conn_b" pos="-0.075 0 0" euler="0 0 180"/>
    </body>
  </worldbody>
  <equality>
    <weld name="magnet_black_blue" body1="black" body2="blue" active="false" solref="0.01 1"/>
  </equality>
</mujoco>
"""
CONNECTORS = ["black_conn_a", "black_conn_b", "blue_conn_a", "blue_conn_b"]


def make(gap_m=0.005, yaw_deg=0.0, lateral_m=0.0, config=None):
    """Blue's connector b sits ``gap_m`` in front of black's connector a (and ``lateral_m`` to
    the side), with blue turned ``yaw_deg`` about that connector."""
    yaw = math.radians(yaw_deg)
    connector = np.array([0.075 + gap_m, lateral_m])
    center = connector + 0.075 * np.array([math.cos(yaw), math.sin(yaw)])
    xml = SCENE.format(x=center[0], y=center[1], yaw=yaw_deg)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, MagnetSystem(model, CONNECTORS, config or MagnetConfig())


def gap(data, model):
    a = data.site_xpos[model.site("black_conn_a").id]
    b = data.site_xpos[model.site("blue_conn_a").id]
    c = data.site_xpos[model.site("blue_conn_b").id]
    return min(np.linalg.norm(a - b), np.linalg.norm(a - c))


def step(model, data, magnets, seconds, force=None):
    events = []
    blue = model.body("blue").id
    for _ in range(int(seconds / model.opt.timestep)):
        if force is not None:
            data.xfrc_applied[blue, :3] = force
        mujoco.mj_step(model, data)
        events += magnets.update(data)
    return events


def test_aligned_connectors_latch_and_close_the_gap():
    model, data, magnets = make(gap_m=0.009)
    events = step(model, data, magnets, 0.3)
    assert [e.kind for e in events] == ["latched"]
    assert {events[0].first, events[0].second} == {"black_conn_a", "blue_conn_b"}
    assert gap(data, model) < 0.001  # the faces were pulled flush


@pytest.mark.parametrize("yaw_deg", [20.0, -20.0])
def test_misaligned_beyond_the_capture_angle_does_not_latch(yaw_deg):
    model, data, magnets = make(gap_m=0.003, yaw_deg=yaw_deg)
    assert not step(model, data, magnets, 0.1)


def test_within_the_capture_angle_latches():
    model, data, magnets = make(gap_m=0.004, yaw_deg=10.0, lateral_m=0.003)
    assert [e.kind for e in step(model, data, magnets, 0.1)] == ["latched"]


def test_too_far_does_not_latch():
    model, data, magnets = make(gap_m=0.015)
    assert not step(model, data, magnets, 0.1)


def test_no_latch_from_behind_or_through_the_block():
    # blue overlaps black so that its connector sits 6 mm inside black, behind black's face
    model, data, magnets = make(gap_m=-0.006)
    assert not step(model, data, magnets, 0.1)


def test_finite_strength_pull_breaks_push_holds():
    config = MagnetConfig(strength_n=5.0, shear_strength_n=50.0)
    model, data, magnets = make(gap_m=0.007, config=config)
    assert step(model, data, magnets, 0.2)[0].kind == "latched"
    # black is free too: a force F on blue loads the latch with about F/2
    assert not step(model, data, magnets, 0.3, force=(-30.0, 0.0, 0.0))  # compression
    assert not step(model, data, magnets, 0.3, force=(6.0, 0.0, 0.0))  # 3 N of tension
    events = step(model, data, magnets, 0.3, force=(14.0, 0.0, 0.0))  # 7 N of tension
    assert [e.kind for e in events] == ["released"] and "pulled apart" in events[0].reason
    assert gap(data, model) > 0.012  # pulled away, and no re-latch while still in range


def test_config_validation():
    with pytest.raises(ValueError, match="capture_angle_deg"):
        MagnetConfig(capture_angle_deg=120.0)
    with pytest.raises(ValueError, match="strength_n"):
        MagnetConfig(strength_n=-1.0)
    assert math.isclose(MagnetConfig().capture_distance_m, 0.012)


def test_the_screen_passes_over_far_blocks_and_latched_pairs():
    """The screen of every magnet update looks only at connectors that could latch: a block
    pair out of reach is passed over, a pair within reach is measured connector by connector,
    and a latched pair leaves the screen until the latch is released."""
    _, data, magnets = make(gap_m=0.05)  # origins 0.2 m apart: out of reach (0.162 m)
    assert not magnets._any_pair_near(data)
    _, data, magnets = make(gap_m=0.0, lateral_m=0.03)  # within reach, connectors 30 mm apart
    assert not magnets._any_pair_near(data)
    _, data, magnets = make(gap_m=0.005)
    assert magnets._any_pair_near(data)
    assert magnets.update(data) and magnets.latches
    assert not magnets._screen  # the only pair of blocks is latched
    magnets.reset(data)
    assert magnets._screen and magnets._any_pair_near(data)
