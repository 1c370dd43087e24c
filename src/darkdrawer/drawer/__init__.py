"""The drawer: p objects in a dark 2x3 drawer, retrieved by touch given a picture of one of them.

``layout`` is the drawer's fixed geometry, ``mode`` its two modes (clamped, free: one Mode
each, the registry MODES), ``scene`` builds the drawer and holds its clamp rule and success
tests, ``trial`` draws a problem, ``env`` is DrawerRetrieval-v0 (the agent's only way into the
simulation), ``agent`` the scripted agent (search every compartment by touch, explore, decide,
grasp, lift out), ``policy`` its settings, ``grasping`` the grasps, ``tune`` their selection
on training objects, ``identify`` the Identifier contract, ``baseline`` the pixel-template baseline,
``retrieval`` one trial, ``runner`` many (``retrieve(objects, ...)``), ``recording`` each as
a LeRobot episode.
"""

from darkdrawer.drawer.agent import Agent, EpisodeOver, Found, Hand, HandModel
from darkdrawer.drawer.baseline import PixelTemplateIdentifier
from darkdrawer.drawer.env import DrawerRetrievalEnv
from darkdrawer.drawer.grasping import ByHeight, FreeGrasp, Grasp, Portfolio
from darkdrawer.drawer.identify import Identifier, check_images, check_touch, choose
from darkdrawer.drawer.layout import (
    DRAWER_SLIDE_RANGE,
    MAX_OBJECTS,
    MIN_OBJECTS,
    OUT_HEIGHT,
    RIM_HEIGHT,
    SLIDES,
    check_p,
    compartment_centres,
    hand_home,
    path_order,
    rest_pose,
)
from darkdrawer.drawer.mode import MODES, Mode, get_mode, load_grasp
from darkdrawer.drawer.policy import Policy, policy_for, tuned_grasp
from darkdrawer.drawer.retrieval import (
    CAUSES,
    TouchQuery,
    draw_distances,
    failure_cause,
    run_agent,
    run_trial,
)
from darkdrawer.drawer.runner import retrieve
from darkdrawer.drawer.scene import (
    DRAWER_CAMERA,
    HOLDING,
    LOWERING,
    OFF,
    RAISING,
    Drawer,
    DrawerConfig,
    build_spec,
    dock_slides,
)
from darkdrawer.drawer.trial import (
    Trial,
    query_image,
    query_images,
    sample_trial,
    split_objects,
    trial_drawer,
)

__all__ = [
    "CAUSES", "DRAWER_CAMERA", "DRAWER_SLIDE_RANGE", "HOLDING", "LOWERING", "MAX_OBJECTS",
    "MIN_OBJECTS", "MODES", "OFF", "OUT_HEIGHT", "RAISING", "RIM_HEIGHT", "SLIDES", "Agent",
    "ByHeight",
    "Drawer", "DrawerConfig", "DrawerRetrievalEnv", "EpisodeOver", "Found", "FreeGrasp",
    "Grasp", "Hand", "HandModel", "Identifier", "Mode", "PixelTemplateIdentifier", "Policy",
    "Portfolio",
    "TouchQuery", "Trial", "build_spec", "check_images", "check_p", "check_touch", "choose",
    "compartment_centres", "dock_slides", "draw_distances", "failure_cause", "get_mode",
    "hand_home", "load_grasp", "path_order", "policy_for", "query_image", "query_images",
    "rest_pose", "retrieve", "run_agent", "run_trial", "sample_trial", "split_objects",
    "trial_drawer", "tuned_grasp",
]
