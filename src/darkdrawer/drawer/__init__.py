"""The drawer: p objects in a dark 2x3 drawer, retrieved by touch given a picture of one of them.

``scene`` builds the drawer (clamped or free mode) and holds its clamp rule and success tests,
``agent`` is the scripted agent (search every compartment by touch, explore, grasp, lift out),
``grasping`` the grasps, ``tune`` their selection on training objects, ``identify`` the
Identifier contract and the oracle, ``retrieval`` the whole task: ``retrieve(objects, ...)``.
"""

from darkdrawer.drawer.agent import Agent, Found, Hand
from darkdrawer.drawer.grasping import FreeGrasp, Grasp, default_grasps, load_grasp
from darkdrawer.drawer.identify import (
    Identifier,
    OracleIdentifier,
    check_images,
    check_touch,
    choose,
)
from darkdrawer.drawer.retrieval import (
    Trial,
    decide,
    draw_distances,
    query_image,
    query_images,
    retrieve,
    run_trial,
    sample_trial,
    split_objects,
    trial_drawer,
)
from darkdrawer.drawer.scene import (
    DRAWER_CAMERA,
    DRAWER_SLIDE_RANGE,
    HOLDING,
    LOWERING,
    MAX_OBJECTS,
    MIN_OBJECTS,
    MODES,
    OFF,
    OUT_HEIGHT,
    RAISING,
    RIM_HEIGHT,
    SLIDES,
    Drawer,
    DrawerConfig,
    build_spec,
    check_p,
    compartment_centres,
    dock_slides,
    hand_home,
    path_order,
    rest_pose,
)

__all__ = [
    "DRAWER_CAMERA", "DRAWER_SLIDE_RANGE", "HOLDING", "LOWERING", "MAX_OBJECTS", "MIN_OBJECTS",
    "MODES", "OFF", "OUT_HEIGHT", "RAISING", "RIM_HEIGHT", "SLIDES", "Agent", "Drawer",
    "DrawerConfig", "Found", "FreeGrasp", "Grasp", "Hand", "Identifier", "OracleIdentifier",
    "Trial",
    "build_spec", "check_images", "check_p", "check_touch", "choose", "compartment_centres",
    "decide", "default_grasps", "dock_slides", "draw_distances", "hand_home", "load_grasp",
    "path_order", "query_image", "query_images", "rest_pose", "retrieve", "run_trial",
    "sample_trial", "split_objects", "trial_drawer",
]
