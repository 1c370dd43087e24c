"""The hand model: names, counts, order, couplings, and where touch is felt."""

import mujoco
import numpy as np
import pytest

from darkdrawer.sim import hand, routine, scene


@pytest.fixture(scope="module")
def free_hand():
    """The hand alone in free air: (model, spec)."""
    spec = scene.new_spec()
    hand.add_hand(spec, scene.hand_home())
    return spec.compile()


def test_model_facts(free_hand):
    m = free_hand
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == hinge]
    assert hinges == list(hand.JOINT_NAMES) and len(hinges) == 22
    for name in hinges:
        np.testing.assert_allclose(m.joint(name).range, hand.JOINT_RANGES[name])
    assert [m.actuator(i).name for i in range(m.nu)] == list(hand.ACTUATOR_NAMES)
    assert m.nu == 16
    assert [m.sensor(i).name for i in range(m.nsensor)] == list(hand.TOUCH_SENSORS)
    assert m.nsensor == 19 and m.nsensordata == 19
    assert all(m.sensor_type[i] == mujoco.mjtSensor.mjSENS_TOUCH for i in range(m.nsensor))
    assert hand.TOUCH_SENSORS[0] == "S_palm_thumb" and hand.TOUCH_SENSORS[-1] == "S_pinky_distal"


def test_hand_facts_json_matches_model(free_hand):
    facts = hand.hand_facts()
    assert [j["name"] for j in facts["joints"]] == list(hand.JOINT_NAMES)
    assert [a["name"] for a in facts["actuators"]] == list(hand.ACTUATOR_NAMES)
    for a in facts["actuators"]:
        np.testing.assert_allclose(free_hand.actuator(a["name"]).ctrlrange, a["ctrlrange"])
    assert facts["touch_sensors"] == list(hand.TOUCH_SENSORS)
    assert len(facts["couplings"]) == 9
    assert len(hand.hand_hash()) == 16


def test_couplings_hold_during_motion(free_hand):
    m = free_hand
    d = mujoco.MjData(m)
    ctrl = routine.controls(300)
    q = lambda name: d.qpos[m.joint(name).qposadr[0]]  # noqa: E731
    worst = 0.0
    for t, c in enumerate(ctrl):
        d.ctrl[:] = c
        mujoco.mj_step(m, d)
        if t < 30:
            continue
        for f in hand.FINGERS:
            worst = max(worst, abs(q(f"{f}_PIP") - q(f"{f}_MCP")))
            worst = max(worst, abs(q(f"{f}_DIP") - 0.00805 / 0.00705 * q(f"{f}_PIP")))
        worst = max(worst, abs(q("ring_ABD") - 0.5 * q("pinky_ABD")))
    assert worst < 0.05, worst
    # and the curled fingers really curled
    assert q("index_PIP") > 0.0


def test_free_air_gives_zero_touch(free_hand):
    """No self-contact is ever sensed: the whole routine in free air reads zero everywhere."""
    m = free_hand
    d = mujoco.MjData(m)
    for c in routine.controls():
        d.ctrl[:] = c
        mujoco.mj_step(m, d)
        assert not d.sensordata.any()


def _hand_over_block(half, pos):
    spec = scene.new_spec()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(pos),
        contype=hand.WORLD_CONTYPE, conaffinity=hand.WORLD_CONAFFINITY,
    )
    hand.add_hand(spec, scene.hand_home())
    return spec.compile()


def test_finger_pressed_on_fixed_box_is_felt_by_that_finger_only():
    """A block under the index finger only: curling the index presses it; nothing else feels."""
    m = _hand_over_block((0.008, 0.04, 0.02), (0.0, 0.0, 0.0))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    index_x = d.xpos[m.body("index_proximal").id][0]
    m = _hand_over_block((0.008, 0.04, 0.02), (index_x, -0.06, 0.0))
    d = mujoco.MjData(m)
    ctrl = routine.pose_vector({"index_MCP": 1.5})
    felt = np.zeros(19)
    for _ in range(150):
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
        felt = np.maximum(felt, d.sensordata)
    index = [i for i, s in enumerate(hand.TOUCH_SENSORS) if s.startswith("S_index")]
    assert felt[index].max() > 0.1
    others = np.delete(felt, index)
    names = np.delete(np.array(hand.TOUCH_SENSORS), index)
    assert not others.any(), dict(zip(names, others, strict=True))
