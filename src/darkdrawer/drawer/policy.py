"""What the scripted agent does in a drawer, as one frozen value resolved once per run.

A Policy holds every setting of the agent (agent.py): its grasp and how many times it tries
it, how often it explores a compartment before it decides (the sequential decision of
``Agent.decide``), whether it grasps by touch, and the routine, aim and control steps its
identifier's touch was explored with. ``policy_for`` resolves it from the mode's defaults
(each chosen on training or validation objects, with its command), an identifier's checkpoint
and a user's overrides; a run sends it to its workers as it is. The Mode (mode.py) says what
the scene is; the Policy what the agent does in it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from darkdrawer.drawer.grasping import ByHeight, FreeGrasp, Grasp, Portfolio
from darkdrawer.drawer.mode import Mode, get_mode
from darkdrawer.sim import routine as routines

# Each mode's grasp, chosen by ``source`` on training objects only (never the novel ones);
# ``confirm_success``: its success over the 48 fresh confirmation placements of the search.
# The docs: docs/results.md, "Grasps" (the table), docs/selection-log.md, "The grasps".
TUNED = {
    "clamped": {
        "source": "darkdrawer tune-grasp --mode clamped --candidates 64 --rounds 1 --workers 2",
        "confirm_success": 0.979,
        "grasp": {"pre_fingers": 0.3836, "pre_abd": 1.5458, "pre_mcp": 0.0993, "pre_pip": 0.053,
                  "grip_abd": 1.041, "grip_mcp": 0.878, "grip_pip": 0.3653, "grip_dip": 0.5091,
                  "fingers": 1.1305, "dx": -0.0196, "dy": 0.0725, "dz": -0.0477, "flex": 0.6,
                  "pro": -0.6328},
    },
    "free": {
        "source": "darkdrawer tune-grasp --set procedural:300 --mode free --candidates 400 "
                  "--rounds 5 --trials 64 --seed 1 --workers 2",
        "confirm_success": 0.667,
        "grasp": {"pre_fingers": 0.0114, "pre_abd": 2.0, "pre_mcp": 0.5112, "pre_pip": 0.5972,
                  "grip_abd": 1.3287, "grip_mcp": 0.747, "grip_pip": 0.5498, "grip_dip": 0.2924,
                  "fingers": 0.9569, "wrist_flex": 0.3311, "wrist_pro": -0.0844,
                  "wrist_udev": -0.26, "spread": 0.2627, "height": 0.4135, "dx": -0.0002,
                  "dy": -0.0091, "press": 0.0245, "flex": -0.1322, "pro": -0.0175},
    },
}
# Grasps tried while the hand comes up empty. The free mode's 5: chosen on validation drawers,
# `darkdrawer grasp-score --set procedural-val:100 --attempts N --trials 96 --workers 2`. The
# clamped mode's 5 (the ones after the first its fallback, the free grasp): chosen on
# validation drawers, `darkdrawer retrieve --checkpoint joint-sequence --mode clamped --set
# procedural-val:40 --split all --p 3 --trials 200 --workers 2 --attempts 5` (0.850 against
# 0.745 for one attempt; docs/selection-log.md, "The clamped drawer's second attempts").
ATTEMPTS = {"clamped": 5, "free": 5}
# The sequential decision (Agent.decide): the nearest two compartments are explored again,
# up to EXPLORATIONS explorations each, while the second's distance to the query is within
# MARGIN (relative) of the first's. Both modes' chosen on validation drawers of
# procedural-val:40, `darkdrawer retrieve --set procedural-val:40 --split all --p 3 --trials
# 200 --workers 2 --explorations N --margin M` (docs/selection-log.md, "The free drawer's
# levers"): free (5, 0.2) with its felt-aim model; clamped 1, the search alone.
EXPLORATIONS = {"clamped": 1, "free": 5}
MARGIN = {"clamped": 0.0, "free": 0.2}
# where the free mode explores: the routine about the compartment's centre, or about where the
# claw felt the object (Agent.feel), or the routine in hand (routine.HELD) once it is grasped
# where it was felt and lifted a few centimetres (Agent.feel_in_hand); a store records its
# episodes' aim, a checkpoint its store's
AIMS = ("centre", "felt", "hand")


@dataclass(frozen=True)
class Policy:
    """Every setting of the scripted agent (agent.py) in one drawer mode."""

    mode: Mode
    grasp: Grasp | FreeGrasp | Portfolio | ByHeight  # of the mode's class (Mode.grasp_class)
    attempts: int = 1  # grasps tried while the hand comes up empty
    explorations: int = 1  # the most explorations of one compartment before the choice
    margin: float = 0.0  # explore the nearest two again while the second is within it
    budget: int | None = None  # ... and while the trial has used fewer control steps (None: any)
    touch_grasp: bool = False  # free mode: close, lift and regrasp by touch (Agent.touch_grasp)
    routine: str = routines.ROUTINE_NAME  # the routine the identifier's touch was explored with
    aim: str = "centre"  # where the free mode runs it (AIMS)
    steps: int = routines.DEFAULT_STEPS  # control steps of one exploration
    # clamped mode: what attempts after the first run. A missed clamped grasp has let the
    # object go, so it lies free: the free mode's grasp, where the claw feels it (None: the
    # clamped grasp again from the dock)
    fallback: FreeGrasp | Portfolio | ByHeight | None = None

    def validate(self, drawer: Mode | None = None) -> None:
        """Raise ValueError naming the first bad setting (or that the policy is another mode's
        than the ``drawer``'s it is to run in)."""
        if drawer is not None and self.mode is not get_mode(drawer):
            raise ValueError(f"a {self.mode} policy for the {get_mode(drawer)} drawer")
        runs = self.mode.grasp_class
        if not (isinstance(self.grasp, runs) or runs is FreeGrasp
                and isinstance(self.grasp, Portfolio | ByHeight)):
            raise ValueError(f"the {self.mode} mode runs a {self.mode.grasp_class.__name__}, "
                             f"got a {type(self.grasp).__name__}")
        for name in ("attempts", "explorations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.margin >= 0:
            raise ValueError(f"margin is a relative distance >= 0 (0: never), got {self.margin}")
        if self.budget is not None and self.budget < 0:
            raise ValueError(f"budget is control steps >= 0 (None: any), got {self.budget}")
        if self.fallback is not None and not (self.mode.clamped and isinstance(
                self.fallback, FreeGrasp | Portfolio | ByHeight)):
            raise ValueError("fallback is the clamped mode's: a free grasp (or a portfolio or "
                             "height-chosen pair) for the attempts after its first")
        if self.touch_grasp and self.mode.clamped:
            raise ValueError("touch_grasp is the free mode's (the clamp hands the object over)")
        check_aim(self.aim, self.mode.clamped, "the clamped mode (its clamp holds the object at "
                  "the centre)")
        routines.named(self.routine)  # an unknown name: ValueError
        if self.steps < len(routines.ROUTINE):
            raise ValueError(f"steps must be >= {len(routines.ROUTINE)}, got {self.steps}")

    def to_json(self) -> dict:
        """The settings by name, as a result JSON records them."""
        out = {k: v for k, v in asdict(self).items() if k not in ("mode", "grasp", "fallback")}
        out["fallback"] = None if self.fallback is None else self.fallback.to_json()
        out["margin"] = None if math.isinf(self.margin) else self.margin  # JSON has no inf
        return {"mode": self.mode.name, "grasp": self.grasp.to_json(), **out}


def check_aim(aim: str, clamped: bool, there: str) -> None:
    """Raise ValueError unless ``aim`` is one of AIMS, and the centre's where the object is
    ``clamped`` (``there`` names that place in the message)."""
    if aim not in AIMS:
        raise ValueError(f"aim must be one of {', '.join(AIMS)}, got {aim!r}")
    if aim != AIMS[0] and clamped:
        raise ValueError(f"aim must be {AIMS[0]!r} in {there}")


def tuned_grasp(mode: Mode | str) -> Grasp | FreeGrasp | Portfolio | ByHeight:
    """The grasp chosen for ``mode`` (TUNED)."""
    mode = get_mode(mode)
    return mode.make(TUNED[mode.name]["grasp"])


def policy_for(mode: Mode | str, identifier=None, *, grasps: dict | None = None,
               **overrides) -> Policy:
    """The policy of ``mode``: its defaults, the routine, aim and steps of ``identifier``'s
    checkpoint (the paper's routine, the centre and 500 steps without one), a grasp of
    ``grasps`` (mode or name -> grasp) for the mode, then ``overrides`` by field name (None:
    the default); validated. A clamped policy of more than one attempt falls back on the free
    mode's grasp of ``grasps`` (default its TUNED), or on the override ``fallback``."""
    mode = get_mode(mode)
    checkpoint = getattr(identifier, "checkpoint", None) or {}

    def grasp_of(m: Mode):
        return next((g for k, g in (grasps or {}).items() if get_mode(k) is m), tuned_grasp(m))

    grasp = grasp_of(mode)
    if mode.clamped and (overrides.get("attempts") or ATTEMPTS[mode.name]) > 1:
        overrides.setdefault("fallback", grasp_of(get_mode("free")))
    policy = Policy(mode, grasp, ATTEMPTS[mode.name], EXPLORATIONS[mode.name],
                    MARGIN[mode.name], routine=checkpoint.get("routine", routines.ROUTINE_NAME),
                    aim=checkpoint.get("aim", AIMS[0]),
                    steps=checkpoint.get("steps", routines.DEFAULT_STEPS))
    policy = replace(policy, **{k: v for k, v in overrides.items() if v is not None})
    policy.validate()
    return policy
