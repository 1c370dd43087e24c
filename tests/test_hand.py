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
    ellipsoid = mujoco.mjtGeom.mjGEOM_ELLIPSOID
    assert (m.site_type[m.sensor_objid[:m.nsensor]] == ellipsoid).all()  # on ellipsoid sites
    # 13 position actuators on the MPL's actuated hinges, then the x/y/z slides: 16
    slide = mujoco.mjtJoint.mjJNT_SLIDE
    assert [int(m.jnt_type[j]) for j in m.actuator_trnid[:, 0]] == [hinge] * 13 + [slide] * 3
    assert [m.joint(j).name for j in m.actuator_trnid[13:, 0]] == [s for s, _ in hand.SLIDES]
    np.testing.assert_array_equal(m.actuator_biasprm[:, 1], -m.actuator_gainprm[:, 0])


def test_the_hand_cannot_collide_with_itself(free_hand):
    """Contact bit masks: no pair of the hand's geoms can collide; the MPL's adjacent-link
    exclusions are kept as well (palm with each finger's and the thumb's first links, the
    wrist's links)."""
    m = free_hand
    hand_geoms = np.flatnonzero(m.geom_contype | m.geom_conaffinity)
    assert len(hand_geoms) == 20
    t, a = m.geom_contype[hand_geoms], m.geom_conaffinity[hand_geoms]
    assert not ((t[:, None] & a[None]) | (t[None] & a[:, None])).any()
    assert m.nexclude == 8


def test_hand_facts_json_matches_model(free_hand):
    facts = hand.hand_facts()
    assert [j["name"] for j in facts["joints"]] == list(hand.JOINT_NAMES)
    assert [a["name"] for a in facts["actuators"]] == list(hand.ACTUATOR_NAMES)
    for a in facts["actuators"]:
        np.testing.assert_allclose(free_hand.actuator(a["name"]).ctrlrange, a["ctrlrange"])
    assert facts["touch_sensors"] == list(hand.TOUCH_SENSORS)
    assert len(facts["couplings"]) == 9
    # the hand's layout as datasets record it: this changes only when the hand does
    assert hand.hand_hash() == "8e3b71144dc44ebe"


def test_couplings_hold_during_motion(free_hand):
    """PIP follows MCP and DIP follows PIP (1.14) per finger, ring_ABD = 0.5 pinky_ABD, through
    the whole routine in free air after its first 30 steps. Largest errors measured (this
    loop): 0.0127 rad (PIP), 0.0074 rad (DIP), 5.7e-5 rad (ring); the bounds are 1.5x those."""
    m = free_hand
    d = mujoco.MjData(m)
    q = lambda name: d.qpos[m.joint(name).qposadr[0]]  # noqa: E731
    worst, curl = np.zeros(3), 0.0
    for t, c in enumerate(routine.controls()):
        d.ctrl[:] = c
        mujoco.mj_step(m, d)
        if t < 30:
            continue
        for f in hand.FINGERS:
            worst[0] = max(worst[0], abs(q(f"{f}_PIP") - q(f"{f}_MCP")))
            worst[1] = max(worst[1], abs(q(f"{f}_DIP") - 0.00805 / 0.00705 * q(f"{f}_PIP")))
        worst[2] = max(worst[2], abs(q("ring_ABD") - 0.5 * q("pinky_ABD")))
        curl = max(curl, q("index_PIP"))
    assert (worst < [0.019, 0.011, 8.5e-5]).all(), worst
    assert curl > 1.1, curl  # the curled fingers really curled: 1.22 rad measured


def test_free_air_gives_zero_touch(free_hand):
    """No self-contact: the whole routine in free air makes no contact and reads zero everywhere."""
    m = free_hand
    d = mujoco.MjData(m)
    for c in routine.controls():
        d.ctrl[:] = c
        mujoco.mj_step(m, d)
        assert d.ncon == 0 and not d.sensordata.any()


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
