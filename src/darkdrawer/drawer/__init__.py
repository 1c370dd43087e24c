"""The drawer: p objects in a dark 2x3 drawer, retrieved by touch given a picture of one of them.

``scene`` builds the drawer and holds its clamp rule and success tests, ``agent`` is the
scripted agent's path (explore every compartment, grasp, lift out), ``identify`` the
Identifier contract and the oracle, ``retrieval`` the whole task: ``retrieve(objects, ...)``.
"""

from darkdrawer.drawer.agent import Segment, approach, exploration, explore, grasp, move, run
from darkdrawer.drawer.identify import (
    Identifier,
    OracleIdentifier,
    check_images,
    check_touch,
    choose,
)
from darkdrawer.drawer.retrieval import (
    Trial,
    inset_query,
    query_image,
    query_images,
    retrieve,
    run_trial,
    sample_trial,
    split_objects,
)
from darkdrawer.drawer.scene import (
    DRAWER_CAMERA,
    DRAWER_SLIDE_RANGE,
    HOLDING,
    LOWERING,
    MAX_OBJECTS,
    MIN_OBJECTS,
    OFF,
    OUT_HEIGHT,
    RAISING,
    SLIDES,
    Drawer,
    DrawerConfig,
    build_spec,
    check_p,
    compartment_centres,
    hand_home,
    path_order,
    rest_pose,
)

__all__ = [
    "DRAWER_CAMERA", "DRAWER_SLIDE_RANGE", "HOLDING", "LOWERING", "MAX_OBJECTS", "MIN_OBJECTS",
    "OFF", "OUT_HEIGHT", "RAISING", "SLIDES", "Drawer",
    "DrawerConfig", "Identifier", "OracleIdentifier", "Segment", "Trial", "approach",
    "build_spec", "check_images", "check_p", "check_touch", "choose", "compartment_centres",
    "explore", "exploration", "grasp", "hand_home", "inset_query", "move", "path_order",
    "query_image", "query_images", "rest_pose", "retrieve", "run", "run_trial", "sample_trial",
    "split_objects",
]
