"""The drawer's fixed geometry: its layout, its static body, the hand's home and reach.

Layout (world frame, metres): the drawer's floor is z = 0. ROWS x COLS compartments of PITCH,
centred on (0, 0), each hold at most one object. Low dividers (DIVIDER_HEIGHT) keep the
objects apart; the outer walls stand taller (RIM_HEIGHT) and leave room for the hand's reach.
The hand (hand.add_hand) hangs at ``hand_home()``, the palm above the drawer's centre at
travel height, moved by its x/y/z slides; the drawer widens their travel to
DRAWER_SLIDE_RANGE. All of it is what the agent may know (scene.py: the rest is the
simulator's).
"""

from __future__ import annotations

import mujoco
import numpy as np

from darkdrawer.sim import hand, scene

ROWS, COLS = 2, 3
PITCH = (0.22, 0.21)  # m, along x (columns) and y (rows): the hand exploring one compartment
# reaches 16 cm to +x (thumb) and 14.5 cm to -y (fingers): no neighbour is ever touched
MIN_OBJECTS, MAX_OBJECTS = 2, ROWS * COLS
FLOOR_THICKNESS = 0.012  # m
WALL_THICKNESS = 0.008  # m
DIVIDER_HEIGHT = 0.01  # m, below the hand's lowest reach during exploration in both modes
RIM_HEIGHT = 0.06  # m, the outer walls
WALL_BOUNDS = ((-0.34, 0.39), (-0.28, 0.22))  # m, inner faces of the outer walls (x, y): out
# of the reach of the exploring hand (its fingertips reach 14.5 cm to -y, its thumb 16 cm to +x)
CLAMP_HEIGHT = 0.08  # m, clamp points above the floor: above every object's resting centre
FREE_OFFSET = 0.03  # m, free mode: largest offset of an object from its compartment's centre
TRAVEL_HEIGHT = 0.19  # m, the mount's height at home: the open hand clears every object
DRAWER_SLIDE_RANGE = {"slide_x": (-0.28, 0.28), "slide_y": (-0.16, 0.19),
                      "slide_z": (-0.16, 0.22)}  # m, about hand_home()
OUT_HEIGHT = RIM_HEIGHT + 0.06  # m, a retrieved object's lowest point is above this
HOME_OFFSET = np.subtract(scene.hand_home(), scene.OBJECT_POS)  # m, mount minus object centre
DRAWER_RGBA = (0.45, 0.32, 0.22, 1.0)
DRAWER_GROUP = scene.FLOOR_GROUP  # drawn in figures, never in object images
SLIDES = slice(len(hand.ACTUATOR_NAMES) - 3, None)  # slide columns of a control vector
SLIDE_Z = hand.ACTUATOR_NAMES.index("A_slide_z")


def compartment_centres() -> np.ndarray:
    """Centres of the compartments on the floor, row-major from -y: (ROWS*COLS, 2) m."""
    xs = (np.arange(COLS) - (COLS - 1) / 2) * PITCH[0]
    ys = (np.arange(ROWS) - (ROWS - 1) / 2) * PITCH[1]
    return np.array([(x, y) for y in ys for x in xs])


def path_order(compartments=range(MAX_OBJECTS)) -> list[int]:
    """Compartments in the order the agent visits them: a snake through the rows."""
    return sorted(compartments, key=lambda c: (c // COLS, c % COLS if (c // COLS) % 2 == 0
                                               else -(c % COLS)))


def hand_home() -> np.ndarray:
    """World position of the hand mount at home (3,) m: the palm above the drawer's centre."""
    return np.array([HOME_OFFSET[0], HOME_OFFSET[1], TRAVEL_HEIGHT])


def rest_pose() -> np.ndarray:
    """Actuator targets of the hand at rest at home, every joint at zero: (16,) rad and m.

    The dataset's episodes start from this pose (the exploration scene's qpos0), so the agent
    travels and docks in it.
    """
    return np.zeros(len(hand.ACTUATOR_NAMES))


def check_p(p: int, available: int) -> None:
    """Raise ValueError unless MIN_OBJECTS <= p <= MAX_OBJECTS and p <= ``available``."""
    if not MIN_OBJECTS <= p <= MAX_OBJECTS:
        raise ValueError(f"p must be between {MIN_OBJECTS} and {MAX_OBJECTS} (the drawer has "
                         f"{MAX_OBJECTS} compartments), got {p}")
    if p > available:
        raise ValueError(f"p={p} is more than the {available} objects to choose from")



def _add_box(body, name: str, centre, half) -> None:
    """A drawer part: a box that the objects and the hand collide with."""
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(centre), size=list(half),
                  rgba=list(DRAWER_RGBA), group=DRAWER_GROUP, contype=hand.WORLD_CONTYPE,
                  conaffinity=hand.WORLD_CONAFFINITY, friction=list(scene.FRICTION))


def add_drawer(spec: mujoco.MjSpec) -> None:
    """Floor, outer walls and dividers of the drawer (a static body)."""
    body = spec.worldbody.add_body(name="drawer")
    (x0, x1), (y0, y1) = WALL_BOUNDS
    cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
    t = WALL_THICKNESS
    _add_box(body, "floor", (cx, cy, -FLOOR_THICKNESS / 2),
             (hx + t, hy + t, FLOOR_THICKNESS / 2))
    h = RIM_HEIGHT / 2
    for k, x in enumerate((x0 - t / 2, x1 + t / 2)):
        _add_box(body, f"wall_x{k}", (x, cy, h), (t / 2, hy + t, h))
    for k, y in enumerate((y0 - t / 2, y1 + t / 2)):
        _add_box(body, f"wall_y{k}", (cx, y, h), (hx, t / 2, h))
    d = DIVIDER_HEIGHT / 2
    for k in range(1, COLS):
        x = (k - COLS / 2) * PITCH[0]
        _add_box(body, f"divider_x{k}", (x, cy, d), (t / 4, hy, d))
    for k in range(1, ROWS):
        y = (k - ROWS / 2) * PITCH[1]
        _add_box(body, f"divider_y{k}", (cx, y, d), (hx, t / 4, d))
