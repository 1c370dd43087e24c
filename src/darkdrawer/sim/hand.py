"""The MPL-like hand, built with MjSpec from the published kinematics (docs: mpl-hand-facts).

Palm frame: fingers extend along -y, the palmar surface faces -z, the thumb is on the +x side.
Lengths in metres, angles in radians, masses in kilograms.
"""

from __future__ import annotations

import hashlib
import json
import math

import mujoco

HAND_VERSION = "mpl-like-1"  # bump when geometry, gains or names change

# --- Names: the interface. Order is the MPL order everywhere. -------------------------------

WRIST_JOINTS = ("wrist_PRO", "wrist_UDEV", "wrist_FLEX")
FINGERS = ("index", "middle", "ring", "pinky")
THUMB_JOINTS = ("thumb_ABD", "thumb_MCP", "thumb_PIP", "thumb_DIP")

JOINT_RANGES = {  # rad
    "wrist_PRO": (-1.57, 1.57),
    "wrist_UDEV": (-0.261, 0.785),
    "wrist_FLEX": (-1.04, 1.04),
    "thumb_ABD": (0.0, 2.07),
    "thumb_MCP": (0.0, 1.03),
    "thumb_PIP": (0.0, 1.03),
    "thumb_DIP": (-0.819, 1.28),
    **{
        f"{f}_{j}": r
        for f in FINGERS
        for j, r in (("ABD", (0.0, 0.345)), ("MCP", (-0.785, 1.57)), ("PIP", (0.0, 1.72)),
                     ("DIP", (0.0, 1.38)))
        if not (f == "middle" and j == "ABD")
    },
    "middle_PIP": (0.0, 1.73),
}
JOINT_NAMES = (
    WRIST_JOINTS
    + THUMB_JOINTS
    + tuple(
        f"{f}_{j}" for f in FINGERS for j in ("ABD", "MCP", "PIP", "DIP")
        if not (f == "middle" and j == "ABD")
    )
)

JOINT_ACTUATORS = (  # (joint, ctrlrange rad)
    ("wrist_PRO", (-1.57, 1.57)),
    ("wrist_UDEV", (-0.26, 0.79)),
    ("wrist_FLEX", (-1.0, 1.0)),
    ("thumb_ABD", (0.0, 2.1)),
    ("thumb_MCP", (0.0, 1.0)),
    ("thumb_PIP", (0.0, 1.0)),
    ("thumb_DIP", (-0.82, 1.3)),
    ("index_ABD", (0.0, 0.34)),
    ("index_MCP", (0.0, 1.6)),
    ("middle_MCP", (0.0, 1.6)),
    ("ring_MCP", (0.0, 1.6)),
    ("pinky_ABD", (0.0, 0.34)),
    ("pinky_MCP", (0.0, 1.6)),
)
SLIDES = (("slide_x", (1, 0, 0)), ("slide_y", (0, 1, 0)), ("slide_z", (0, 0, 1)))
SLIDE_RANGE = (-0.12, 0.12)  # m, travel of the whole hand about its home position
CONTROLS = tuple(j for j, _ in JOINT_ACTUATORS) + tuple(s for s, _ in SLIDES)  # actuator order
ACTUATOR_NAMES = tuple(f"A_{c}" for c in CONTROLS)

TOUCH_SENSORS = (
    "S_palm_thumb", "S_palm_pinky", "S_palm_side", "S_palm_back",
    "S_thumb_proximal", "S_thumb_medial", "S_thumb_distal",
    *(f"S_{f}_{seg}" for f in FINGERS for seg in ("proximal", "medial", "distal")),
)

# --- Couplings (MPL): fixed tendons held at zero by tendon equalities. ---------------------
PIP_MCP_COEF = (0.010, -0.010)  # 0.010 PIP - 0.010 MCP = 0: PIP follows MCP 1:1
DIP_PIP_COEF = (0.00705, -0.00805)  # 0.00705 DIP - 0.00805 PIP = 0: DIP = 1.14 PIP
RING_PINKY_ABD = 0.5  # ring_ABD = 0.5 pinky_ABD

# --- Dimensions (m). --------------------------------------------------------------------
WRIST_CHAIN = (0.048, 0.030, 0.026)  # PRO -> UDEV -> FLEX -> palm
PALM_HALF = (0.042, 0.037, 0.012)
PALM_CENTER = (-0.023, -0.034, 0.0)
FINGER_BASE = {
    "index": (0.0099, -0.0658, 0.0010),
    "middle": (-0.0128, -0.0779, 0.0054),
    "ring": (-0.0355, -0.0667, 0.0015),
    "pinky": (-0.0562, -0.0554, -0.0056),
}
ABD_TO_MCP = 0.018
FINGER_LINKS = {  # proximal, medial, distal lengths
    "index": (0.0435, 0.0245, 0.022),
    "middle": (0.0435, 0.0245, 0.024),
    "ring": (0.0435, 0.0245, 0.022),
    "pinky": (0.033, 0.0175, 0.020),
}
FINGER_RADII = {"index": 0.0095, "middle": 0.0095, "ring": 0.009, "pinky": 0.008}  # proximal
LINK_TAPER = (1.0, 0.9, 0.8)  # radius factor proximal, medial, distal
KNUCKLE_RADIUS = 0.75  # ABD link radius factor: inside the palm's thickness
ABD_SIGN = {"index": 1.0, "ring": -1.0, "pinky": -1.0}  # index spreads to +x, ring/pinky to -x
THUMB_BASE = (0.0084, -0.0207, -0.0101)
THUMB_DIR = (0.86, -0.51, 0.0)  # unit direction of the thumb at ABD = 0 (palm plane)
THUMB_LINKS = (0.021, 0.0335, 0.0335, 0.024)  # ABD->MCP, MCP->PIP, PIP->DIP, distal
THUMB_RADII = (0.011, 0.0105, 0.0095, 0.0085)
PALM_MASS = 0.12  # kg
LINK_MASS = 0.005  # kg, each finger and thumb link
WRIST_LINK_MASS = 0.02  # kg

# --- Touch sites: ellipsoid half-sizes (m), generous so that no contact is missed. --------
PALM_PAD_HALF = (0.022, 0.038, 0.012)
PALM_PAD_SHIFT = 0.012  # m, pads reach from the wrist end over the knuckles
PALM_SIDE_HALF = (0.012, 0.032, 0.015)
PALM_BACK_HALF = (0.034, 0.036, 0.012)
SITE_DEPTH = 0.25  # site centre sits this many link radii towards the palmar side
SITE_WIDTH = 1.35  # lateral half-size in link radii
SITE_THICK = 1.35  # normal half-size in link radii: the site encloses the whole link

# --- Actuation and joint dynamics. -----------------------------------------------------
KP_FINGER = 1.0  # N m / rad
KP_WRIST = 4.0  # N m / rad
KP_SLIDE = 300.0  # N / m
DAMPING_FINGER = 0.08  # N m s / rad
DAMPING_WRIST = 0.4  # N m s / rad
DAMPING_SLIDE = 25.0  # N s / m
ARMATURE = 0.005  # kg m^2
ARMATURE_SLIDE = 0.1  # kg

# --- Contact groups: the hand never collides with itself, only with the world. ---------------
HAND_CONTYPE, HAND_CONAFFINITY = 1, 2  # hand-hand: (1 & 2) | (1 & 2) = 0
WORLD_CONTYPE, WORLD_CONAFFINITY = 3, 3  # objects, drawer: collide with the hand and each other
HAND_GEOM_GROUP = 1
SITE_GROUP = 4
HAND_RGBA = (0.78, 0.80, 0.84, 1.0)
JOINT_RGBA = (0.25, 0.27, 0.30, 1.0)
SITE_RGBA = (0.1, 0.85, 0.3, 0.3)


def _capsule(body, length, radius, rgba=HAND_RGBA, name=None, collide=True):
    """Add a capsule along the body's -y axis from the origin, colliding with the world only."""
    return body.add_geom(
        name=name or "",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, -length, 0],
        size=[radius, 0, 0],
        rgba=rgba,
        contype=HAND_CONTYPE if collide else 0,
        conaffinity=HAND_CONAFFINITY if collide else 0,
        group=HAND_GEOM_GROUP,
        mass=LINK_MASS,
    )


def _hinge(body, name, axis, damping=DAMPING_FINGER):
    """Add an MPL hinge with its range."""
    return body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axis),
        range=list(JOINT_RANGES[name]),
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=damping,
        armature=ARMATURE,
    )


def _touch_site(body, sensor, center, half):
    """Add the ellipsoid site of one touch sensor (named like its sensor)."""
    body.add_site(
        name=sensor,
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        pos=list(center),
        size=list(half),
        rgba=SITE_RGBA,
        group=SITE_GROUP,
    )


def _link_site(body, sensor, length, radius, palmar, tip=False):
    """Touch site on the palmar half of a link along -y; ``palmar``: 0 = -x side, 2 = -z side."""
    reach = length + (radius if tip else 0.0)
    center = [0.0, -reach / 2, 0.0]
    half = [SITE_WIDTH * radius, reach / 2 + 0.25 * radius, SITE_WIDTH * radius]
    center[palmar] = -SITE_DEPTH * radius
    half[palmar] = SITE_THICK * radius
    _touch_site(body, sensor, center, half)


def _chain(parent, prefix, joints, lengths, radii, axis, palmar):
    """Add flexion links along -y, one hinge each, with a touch site on the palmar side."""
    pos = (0.0, 0.0, 0.0)
    for seg, joint, length, radius in zip(
        ("proximal", "medial", "distal"), joints, lengths, radii, strict=True
    ):
        link = parent.add_body(name=f"{prefix}_{seg}", pos=list(pos))
        link.gravcomp = 1.0
        _hinge(link, f"{prefix}_{joint}", axis)
        _capsule(link, length, radius)
        _link_site(link, f"S_{prefix}_{seg}", length, radius, palmar, tip=seg == "distal")
        parent, pos = link, (0.0, -length, 0.0)


def _add_finger(spec, palm, finger):
    """Add one finger: ABD (not middle), MCP, PIP, DIP, three touch sites, two couplings."""
    base = palm.add_body(name=f"{finger}_base", pos=list(FINGER_BASE[finger]))
    base.gravcomp = 1.0
    radius = FINGER_RADII[finger]
    if finger in ABD_SIGN:
        _hinge(base, f"{finger}_ABD", (0, 0, ABD_SIGN[finger]))
    _capsule(base, ABD_TO_MCP, radius * KNUCKLE_RADIUS, rgba=JOINT_RGBA)
    knuckle = base.add_body(name=f"{finger}_knuckle", pos=[0, -ABD_TO_MCP, 0])
    knuckle.gravcomp = 1.0
    radii = [radius * t for t in LINK_TAPER]
    _chain(knuckle, finger, ("MCP", "PIP", "DIP"), FINGER_LINKS[finger], radii,
           axis=(1, 0, 0), palmar=2)
    for (a, b), coef in ((("PIP", "MCP"), PIP_MCP_COEF), (("DIP", "PIP"), DIP_PIP_COEF)):
        tendon = spec.add_tendon(name=f"T_{finger}_{a}_{b}")
        tendon.wrap_joint(f"{finger}_{a}", coef[0])
        tendon.wrap_joint(f"{finger}_{b}", coef[1])
        spec.add_equality(
            name=f"E_{finger}_{a}_{b}", type=mujoco.mjtEq.mjEQ_TENDON, name1=tendon.name
        )
    spec.add_exclude(bodyname1="palm", bodyname2=f"{finger}_proximal")


def _add_thumb(spec, palm):
    """Add the thumb: ABD swings it from the palm plane to the palmar side; then MCP, PIP, DIP.

    The base frame is turned about z so that its -y axis is THUMB_DIR; ABD turns about the
    frame's x axis (towards palm -z); flexion turns about -z, curling the thumb towards the
    fingers, so the thumb's palmar side is its -x side.
    """
    ux, uy, _ = THUMB_DIR
    yaw = math.atan2(ux, -uy)  # local x = (-uy, ux): right-handed with -y = THUMB_DIR
    base = palm.add_body(name="thumb_base", pos=list(THUMB_BASE),
                         quat=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    base.gravcomp = 1.0
    _hinge(base, "thumb_ABD", (1, 0, 0))
    _capsule(base, THUMB_LINKS[0], THUMB_RADII[0], rgba=JOINT_RGBA, collide=False)
    knuckle = base.add_body(name="thumb_knuckle", pos=[0, -THUMB_LINKS[0], 0])
    knuckle.gravcomp = 1.0
    _chain(knuckle, "thumb", ("MCP", "PIP", "DIP"), THUMB_LINKS[1:], THUMB_RADII[1:],
           axis=(0, 0, -1), palmar=0)
    spec.add_exclude(bodyname1="palm", bodyname2="thumb_base")
    spec.add_exclude(bodyname1="palm", bodyname2="thumb_proximal")


def _add_palm(parent):
    """Add the palm box with its four touch sites (two pads, the ulnar side, the back)."""
    palm = parent.add_body(name="palm", pos=[0, -WRIST_CHAIN[2], 0])
    palm.gravcomp = 1.0
    palm.add_geom(
        name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(PALM_CENTER), size=list(PALM_HALF),
        rgba=HAND_RGBA, contype=HAND_CONTYPE, conaffinity=HAND_CONAFFINITY,
        group=HAND_GEOM_GROUP, mass=PALM_MASS,
    )
    cx, cy, _ = PALM_CENTER
    hx, _, hz = PALM_HALF
    pad_y = cy - PALM_PAD_SHIFT
    _touch_site(palm, "S_palm_thumb", (cx + hx / 2, pad_y, -hz), PALM_PAD_HALF)
    _touch_site(palm, "S_palm_pinky", (cx - hx / 2, pad_y, -hz), PALM_PAD_HALF)
    _touch_site(palm, "S_palm_side", (cx - hx, cy, 0.0), PALM_SIDE_HALF)
    _touch_site(palm, "S_palm_back", (cx, cy, hz), PALM_BACK_HALF)
    return palm


def add_hand(spec: mujoco.MjSpec, home: tuple[float, float, float],
             slide_range: dict[str, tuple[float, float]] | None = None) -> None:
    """Add the hand to ``spec`` with its wrist mount at ``home`` (m, world frame).

    ``slide_range`` overrides SLIDE_RANGE per slide (m about home), e.g. for the drawer.
    """
    ranges = {name: SLIDE_RANGE for name, _ in SLIDES} | (slide_range or {})
    mount = spec.worldbody.add_body(name="hand_mount", pos=list(home))
    mount.gravcomp = 1.0
    for name, axis in SLIDES:
        mount.add_joint(
            name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axis), range=list(ranges[name]),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=DAMPING_SLIDE,
            armature=ARMATURE_SLIDE,
        )
    mount.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0.10, 0, 0, 0, 0], size=[0.022, 0, 0],
        rgba=JOINT_RGBA, contype=0, conaffinity=0, group=HAND_GEOM_GROUP, mass=0.2,
    )
    parent = mount
    for joint, axis, length in zip(WRIST_JOINTS, ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
                                   (0.0,) + WRIST_CHAIN[:2], strict=True):
        link = parent.add_body(name=f"{joint}_link", pos=[0, -length, 0])
        link.gravcomp = 1.0
        _hinge(link, joint, axis, damping=DAMPING_WRIST)
        link.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, -0.9 * WRIST_CHAIN[0], 0]
            if joint == "wrist_PRO" else [0, 0, 0, 0, -0.02, 0],
            size=[0.02, 0, 0], rgba=JOINT_RGBA, contype=0, conaffinity=0,
            group=HAND_GEOM_GROUP, mass=WRIST_LINK_MASS,
        )
        parent = link
    spec.add_exclude(bodyname1="wrist_PRO_link", bodyname2="wrist_FLEX_link")
    palm = _add_palm(parent)
    spec.add_exclude(bodyname1="wrist_FLEX_link", bodyname2="palm")
    _add_thumb(spec, palm)
    for finger in FINGERS:
        _add_finger(spec, palm, finger)
    spec.add_equality(
        name="E_ring_pinky_ABD", type=mujoco.mjtEq.mjEQ_JOINT, name1="ring_ABD",
        name2="pinky_ABD", data=[0, RING_PINKY_ABD] + [0] * 10,
    )
    for joint, ctrlrange in JOINT_ACTUATORS:
        kp = KP_WRIST if joint.startswith("wrist") else KP_FINGER
        _position_actuator(spec, joint, ctrlrange, kp)
    for name, _ in SLIDES:
        _position_actuator(spec, name, ranges[name], KP_SLIDE)
    for sensor in TOUCH_SENSORS:
        spec.add_sensor(name=sensor, type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensor)


def _position_actuator(spec, joint, ctrlrange, kp):
    """Add the position actuator ``A_<joint>``."""
    act = spec.add_actuator(
        name=f"A_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
        ctrlrange=list(ctrlrange), ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    act.set_to_position(kp=kp)


def joint_angles(targets: dict[str, float]) -> dict[str, float]:
    """Every hinge's angle (rad, within its range) when the actuated joints are at
    ``targets`` (joint name -> rad) and the couplings hold: PIP = MCP, DIP from PIP, ring ABD
    from pinky ABD."""
    dip_per_pip = -DIP_PIP_COEF[1] / DIP_PIP_COEF[0]
    pip_per_mcp = -PIP_MCP_COEF[1] / PIP_MCP_COEF[0]
    angles = {joint: targets.get(joint, 0.0) for joint, _ in JOINT_ACTUATORS}
    for f in FINGERS:
        angles[f"{f}_PIP"] = pip_per_mcp * angles[f"{f}_MCP"]
        angles[f"{f}_DIP"] = dip_per_pip * angles[f"{f}_PIP"]
    angles["ring_ABD"] = RING_PINKY_ABD * angles["pinky_ABD"]
    return {j: min(max(a, JOINT_RANGES[j][0]), JOINT_RANGES[j][1]) for j, a in angles.items()}


def hand_facts() -> dict:
    """The hand's interface as JSON: joints, actuators, couplings, touch sensors in order."""
    couplings = [
        {"type": "tendon", "joints": [f"{f}_PIP", f"{f}_MCP"], "coef": list(PIP_MCP_COEF),
         "meaning": "PIP = MCP"}
        for f in FINGERS
    ] + [
        {"type": "tendon", "joints": [f"{f}_DIP", f"{f}_PIP"], "coef": list(DIP_PIP_COEF),
         "meaning": f"DIP = {DIP_PIP_COEF[1] / -DIP_PIP_COEF[0]:.3f} PIP"}
        for f in FINGERS
    ] + [{"type": "joint", "joints": ["ring_ABD", "pinky_ABD"], "coef": [RING_PINKY_ABD],
          "meaning": f"ring_ABD = {RING_PINKY_ABD} pinky_ABD"}]
    return {
        "version": HAND_VERSION,
        "joints": [{"name": j, "range": list(JOINT_RANGES[j])} for j in JOINT_NAMES],
        "translation": [{"name": s, "axis": list(a), "range": list(SLIDE_RANGE)}
                        for s, a in SLIDES],
        "actuators": [{"name": f"A_{j}", "ctrlrange": list(r)} for j, r in JOINT_ACTUATORS]
        + [{"name": f"A_{s}", "ctrlrange": list(SLIDE_RANGE)} for s, _ in SLIDES],
        "couplings": couplings,
        "touch_sensors": list(TOUCH_SENSORS),
    }


def hand_hash() -> str:
    """Hash of the hand layout (names, ranges, couplings, version): 16 hex digits."""
    blob = json.dumps(hand_facts(), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
