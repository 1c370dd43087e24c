"""The drawer commands: ``retrieve``, ``tune-grasp``, ``grasp-score``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from darkdrawer import artefacts
from darkdrawer.cli.common import (
    Command,
    _add_set,
    _device_argument,
    _executor_arguments,
    _json_argument,
    _object_set,
    _overwrite_argument,
    _print_json,
    _run_options,
    _seed_argument,
    _table,
    _verify_argument,
    _workers_argument,
    at_least,
    write_after,
)
from darkdrawer.options import RunOptions


def _pool_options(args) -> RunOptions:
    """The run-time options, --workers defaulting to all cores here (all the cluster's CPUs
    with Ray)."""
    from darkdrawer.processes import cores

    options = _run_options(args)
    if options.workers is None and options.executor == "local":
        options = dataclasses.replace(options, workers=cores())
    return options


def _mode_argument(p: argparse.ArgumentParser, default: str = "clamped",
                   what: str = "clamped: each object is held at its compartment's clamp point "
                               "while explored (the paper's conditions); free: objects lie where "
                               "they fell") -> None:
    from darkdrawer.drawer.mode import MODES

    p.add_argument("--mode", choices=MODES, default=default, help=f"{what} (default {default})")


def _drawer_setup(args, command: str):
    """The run options, object set, identifier (None: the baseline), drawer config and policy
    of a drawer command's arguments; a warning when the checkpoint explored another scene."""
    from darkdrawer import shipped
    from darkdrawer.drawer import DrawerConfig, load_grasp, policy_for
    from darkdrawer.drawer.identify import InHandCheck
    from darkdrawer.methods.protocol import check_drawer_objects
    from darkdrawer.methods.registry import load_model

    options = _pool_options(args)
    objects = _object_set(args, options)
    name = args.checkpoint or shipped.best(args.mode)  # None: no shipped model for the mode
    if args.explore is not None:
        if args.mode != "free" or args.checkpoint or args.check_in_hand:
            raise ValueError("--explore RUN explores the free drawer by a learned policy and "
                             "identifies by its own encoders: give --mode free, and no "
                             "--checkpoint or --check-in-hand")
        from darkdrawer.exploration.identify import ExplorationIdentifier

        identifier = ExplorationIdentifier(args.explore)
        if not getattr(args, "touch_query", False):
            identifier.require_image()
    else:
        identifier = (None if name in (None, shipped.BASELINE)
                      else load_model(name, verify=options.verify))
    if identifier is not None:
        check_drawer_objects(identifier.checkpoint, objects, args.split)
    if args.check_in_hand is not None:
        if identifier is None or args.mode != "free":
            raise ValueError("--check-in-hand checks a learned model's choice in the free "
                             "drawer: give --checkpoint (or a shipped one) and --mode free")
        checker = load_model(args.check_in_hand, verify=options.verify)
        check_drawer_objects(checker.checkpoint, objects, args.split)
        identifier = InHandCheck(identifier, checker)
    grasps = dict(load_grasp(path) for path in args.grasp or ())
    cfg = DrawerConfig(mode=args.mode)
    mismatch = cfg.mode.mismatch(identifier.checkpoint) if identifier else None
    if mismatch:
        print(f"darkdrawer {command}: warning: {mismatch}", file=sys.stderr)
    policy = policy_for(cfg.mode, identifier, grasps=grasps, attempts=args.attempts,
                        explorations=args.explorations, margin=args.margin,
                        budget=args.budget, touch_grasp=args.touch_grasp or None)
    return options, objects, identifier, cfg, policy


def cmd_record(args) -> int:
    """`darkdrawer record`: the agent's drawer episodes as a LeRobot dataset; exit status."""
    from darkdrawer import lerobot
    from darkdrawer.drawer import retrieve

    lerobot.check_output(args.out, args.overwrite)  # before a model is loaded
    options, objects, identifier, cfg, policy = _drawer_setup(args, "record")
    result = retrieve(objects, identifier, p=args.p, split=args.split, target=args.target,
                      trials=args.episodes, seed=args.seed, progress=not args.json, cfg=cfg,
                      policy=policy, options=options, record=args.out,
                      overwrite=args.overwrite)
    if args.json:
        _print_json({k: v for k, v in result.items() if k != "decisions"})
        return 0
    print(f"{args.episodes} episodes of the {args.mode} drawer, p={args.p}, as a LeRobot dataset "
          f"in {result['record']} (success {result['overall_success']:.3f}, "
          f"{result['sim_steps_per_trial']:.0f} frames an episode on average)")
    return 0


def _drawer_arguments(p: argparse.ArgumentParser, trials: str) -> None:
    """The arguments retrieve and record share; ``trials`` names the count of drawers."""
    p.add_argument("--checkpoint", default=None,
                   help="a checkpoint directory or the run folder holding one, of any method, "
                        "or a shipped model's name (`darkdrawer models`; default: the best "
                        "shipped model of --mode); pixel-template: the baseline, no learning")
    _add_set(p)
    p.add_argument("--split", choices=("train", "novel", "all"), default="novel",
                   help="which objects of the set fill the drawer (default novel)")
    p.add_argument("--p", type=at_least(2), default=3, help="objects in the drawer (2 to 6)")
    p.add_argument("--target", default=None, help="the wanted object in every trial")
    p.add_argument(f"--{trials}", type=at_least(1), default=10, help="drawers to retrieve from")
    _seed_argument(p, "the drawers")
    _mode_argument(p)
    p.add_argument("--grasp", action="append", default=None,
                   help="a grasp JSON of `tune-grasp --out`, for its mode (repeatable; "
                        "default: the modes' chosen grasps)")
    p.add_argument("--attempts", type=at_least(1), default=None,
                   help="grasps tried while the hand comes up empty (default: the mode's, "
                        "5); clamped, each after the first is the free mode's grasp where the "
                        "claw feels the object the clamp let go")
    p.add_argument("--explorations", type=at_least(1), default=None,
                   help="explore the nearest two compartments up to this many times each "
                        "before choosing (default: the mode's, 1 clamped, 5 free)")
    p.add_argument("--margin", type=float, default=None,
                   help="... while the second's distance to the query is within MARGIN "
                        "(relative) of the first's (default: the mode's, 0.2 free; 0: never "
                        "again; inf: up to --explorations every time)")
    p.add_argument("--budget", type=at_least(0), default=None, metavar="STEPS",
                   help="... and while the trial has used fewer than STEPS control steps "
                        "(default: any; the env ends a trial at 24,000)")
    p.add_argument("--touch-grasp", action="store_true",
                   help="free mode: close, lift and grasp again by touch (the closed loop)")
    p.add_argument("--check-in-hand", default=None, metavar="CHECKPOINT",
                   help="free mode: feel the nearest two in hand and let this model (trained "
                        "on a store of `generate --aim hand`) choose between them")
    p.add_argument("--explore", default=None, metavar="RUN",
                   help="free mode: explore by a learned policy (`explore-train --out RUN`) "
                        "and identify by its encoders (the query image by its image encoder; "
                        "with --touch-query, the target's touch by its set encoder)")
    _workers_argument(p)
    _executor_arguments(p)
    _device_argument(p, "where a checkpoint's networks run")
    _verify_argument(p)
    _json_argument(p)


def _record_arguments(p: argparse.ArgumentParser) -> None:
    _drawer_arguments(p, "episodes")
    p.add_argument("--out", required=True, help="a new folder: the LeRobot dataset (v3.0)")
    _overwrite_argument(p, "a LeRobot dataset")


def _query_image(path: str):
    """The grayscale image in the file ``path``: (H, W) uint8; ValueError naming a file that
    is not one."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("L"))
    except (UnidentifiedImageError, OSError) as err:
        raise ValueError(f"--query {path}: not an image file PIL can read ({err})") from None


def cmd_retrieve(args) -> int:
    """`darkdrawer retrieve`: drawer trials with the baseline or a checkpoint; exit status."""

    from darkdrawer.drawer import retrieve

    query = None if args.query is None else _query_image(args.query)
    options, objects, identifier, cfg, policy = _drawer_setup(args, "retrieve")
    result = retrieve(objects, identifier, p=args.p, split=args.split, target=args.target,
                      query=query, trials=args.trials, seed=args.seed, video=args.video,
                      progress=not args.json, cfg=cfg, policy=policy, options=options,
                      touch_query=args.touch_query, video_failures=args.video_failures,
                      video_success=args.video_success)
    if args.json:
        _print_json(result)
        return 0
    rows = [[k, " ".join(d["objects"]), d["target"] or "?", d["chosen"], d["identified"],
             d["grasped"]] for k, d in enumerate(result["decisions"][:args.show])]
    print(_table(rows, ["trial", "drawer", "target", "chosen", "identified", "grasped"]))
    model = getattr(identifier, "identifier", identifier)  # an in-hand check's search model
    who = ("pixel-template baseline" if model is None else
           f"learned exploration {args.explore}" if args.explore else
           f"shipped model {model.checkpoint['shipped']}, method {model.method.name}"
           if model.checkpoint.get("shipped") else
           f"method {model.method.name}, checkpoint {model.checkpoint['directory']}")
    if model is not identifier:
        who += f", checked in hand by {args.check_in_hand}"
    query = "the target's touch (the touch-query ceiling)" if args.touch_query else "its image"
    print(f"\n{args.trials} trials, p={args.p}, {args.mode} mode, {args.split} objects of "
          f"{objects.name!r} ({who}; query: {query}; chance {1 / args.p:.3f}):")
    for key, label in (("identification_accuracy", "identification accuracy"),
                       ("grasp_success_given_identified",
                        "grasp success given correct identification"),
                       ("overall_success", "overall success"),
                       ("empty_recognised", "empty compartments recognised (all, per trial)")):
        value, interval = result[key], result["intervals"].get(key)
        shown = "n/a" if value is None else f"{value:.3f}"
        if interval:
            shown += f"  [{interval[0]:.3f}, {interval[1]:.3f}] (95 %, Wilson)"
        print(f"  {label:48s} {shown}")
    if result["failures"]:
        print("  failures by cause: " + ", ".join(f"{c} {n}" for c, n in
                                                  result["failures"].items()))
    print(f"  {result['seconds_per_trial']:.2f} s per trial")
    if result["video"]:
        print(f"video: {result['video']}")
    if result["success_video"]:
        print(f"video of a success: {result['success_video']}")
    for cause, path in result["failure_videos"].items():
        print(f"video of a failure ({cause}): {path}")
    return 0


def _retrieve_arguments(p: argparse.ArgumentParser) -> None:
    _drawer_arguments(p, "trials")
    p.add_argument("--query", default=None, help="a 64x64 grayscale query image file")
    p.add_argument("--video", default=None, help="MP4 of the first trial")
    p.add_argument("--video-failures", default=None, metavar="DIR",
                   help="MP4s of the first failed trial of each cause, into DIR")
    p.add_argument("--video-success", default=None, metavar="FILE",
                   help="MP4 of the first successful trial")
    p.add_argument("--touch-query", action="store_true",
                   help="the touch-query ceiling: the query is the target's touch from another "
                        "exploration instead of its image")
    p.add_argument("--show", type=int, default=10, help="trials listed in the table")


def cmd_tune_grasp(args) -> int:
    """`darkdrawer tune-grasp`: choose a grasp on training objects; exit status."""
    from darkdrawer.drawer.tune import tune_grasp
    from darkdrawer.jsonio import dumps_json

    if args.portfolio is not None:
        return _tune_portfolio(args)
    if args.out:
        artefacts.claim(args.out, artefacts.JSON)
    options = _pool_options(args)
    objects = _object_set(args, options)
    result = tune_grasp(objects, args.mode, args.candidates, args.trials, args.confirm,
                        args.seed, args.rounds, progress=not args.json, options=options,
                        felt_below=args.felt_below)
    if args.json:
        _print_json(result)
        return write_after(args.out, dumps_json(result))
    ranked = sorted(result["candidates"], key=lambda c: -c["success"])[:args.show]
    rows = [[f"{c['success']:.3f}", "-" if c["confirm_success"] is None
             else f"{c['confirm_success']:.3f}", _numbers(c["grasp"])] for c in ranked]
    print(_table(rows, ["search", "confirm", " ".join(result["grasp"])]))
    low = "" if args.felt_below is None else f", felt below {args.felt_below} m"
    print(f"\nchosen as the {args.mode} grasp on {len(result['objects'])} training objects of "
          f"{objects.name!r}{low}: success {result['confirm_success']:.3f} over {args.confirm} "
          f"fresh placements\n{json.dumps(result['best'])}")
    return write_after(args.out, dumps_json(result))


def _numbers(grasp: dict) -> str:
    """A grasp's JSON as one table cell: its values, numbers by ``:g``."""
    return " ".join(v if isinstance(v, str) else f"{v:g}" for v in grasp.values())


def _tune_portfolio(args) -> int:
    """`darkdrawer tune-grasp --portfolio K`: the free grasps tried in turn; exit status."""
    from darkdrawer.drawer.tune import tune_portfolio
    from darkdrawer.jsonio import dumps_json

    if args.mode != "free" or args.rounds or args.felt_below is not None:
        raise ValueError("--portfolio is the free mode's (--mode free), without --rounds or "
                         "--felt-below")
    if args.out:
        artefacts.claim(args.out, artefacts.JSON)
    options = _pool_options(args)
    objects = _object_set(args, options)
    result = tune_portfolio(objects, args.portfolio, args.candidates, args.trials, args.confirm,
                            args.seed, progress=not args.json, options=options)
    if args.json:
        _print_json(result)
        return write_after(args.out, dumps_json(result))
    rows = [[k + 1, f"{c:.3f}", _numbers(g)] for k, (c, g) in
            enumerate(zip(result["coverage"], result["grasp"]["portfolio"], strict=True))]
    print(_table(rows, ["attempt", "lifted by now", " ".join(result["grasp"]["portfolio"][0])]))
    print(f"\nthe free portfolio of {args.portfolio} on {len(result['objects'])} training objects "
          f"of {objects.name!r}: success {result['confirm_success']:.3f} within "
          f"{args.portfolio} attempts over {args.confirm} fresh placements, against "
          f"{result['confirm_first_alone']:.3f} for its first grasp alone")
    return write_after(args.out, dumps_json(result))


def _tune_grasp_arguments(p: argparse.ArgumentParser) -> None:
    _add_set(p)
    _mode_argument(p, "clamped", "which grasp: the clamped mode's or the free mode's")
    p.add_argument("--candidates", type=at_least(1), default=48,
                   help="random grasps tried (default 48)")
    p.add_argument("--trials", type=at_least(1), default=16,
                   help="placements each candidate is scored on (default 16)")
    p.add_argument("--rounds", type=at_least(0), default=0,
                   help="refinement rounds: perturbations of the best four (default 0)")
    p.add_argument("--confirm", type=at_least(1), default=48,
                   help="fresh placements the best five are scored on again (default 48)")
    p.add_argument("--portfolio", type=at_least(1), default=None, metavar="K",
                   help="free mode: K grasps tried in turn, the mode's chosen grasp first, each "
                        "next the candidate lifting most of what those before it miss")
    p.add_argument("--felt-below", type=float, default=None, metavar="H",
                   help="free mode: tune on placements whose object the claw felt below H m "
                        "alone (the low grasp of a height-chosen pair)")
    _seed_argument(p, "the candidates and placements")
    p.add_argument("--out", default=None, help="write the result (and the grasp) as JSON here")
    p.add_argument("--show", type=int, default=10, help="candidates listed in the table")
    _workers_argument(p)
    _executor_arguments(p)
    _json_argument(p)


def cmd_grasp_score(args) -> int:
    """`darkdrawer grasp-score`: a grasp's success on drawers of a set's objects; exit status."""
    from darkdrawer.drawer.mode import get_mode, load_grasp
    from darkdrawer.drawer.policy import tuned_grasp
    from darkdrawer.drawer.tune import score_grasp

    mode = get_mode(args.mode)
    mode, grasp = load_grasp(args.grasp) if args.grasp else (mode, tuned_grasp(mode))
    options = _pool_options(args)
    objects = _object_set(args, options)
    result = score_grasp(objects, grasp, mode, args.trials, args.seed, progress=not args.json,
                         attempts=args.attempts, options=options,
                         touch_grasp=args.touch_grasp)
    if args.json:
        _print_json(result)
        return 0
    print(f"the {mode} grasp{' of ' + args.grasp if args.grasp else ''} on {args.trials} drawers "
          f"of {len(result['objects'])} objects of {objects.name!r}: success "
          f"{result['success_first_attempt']:.3f} at the first attempt, "
          f"{result['success_within_attempts']:.3f} within {result['attempts']}")
    return 0


def _grasp_score_arguments(p: argparse.ArgumentParser) -> None:
    _add_set(p)
    _mode_argument(p, "free", "the mode whose grasp is scored when no --grasp is given")
    p.add_argument("--grasp", default=None,
                   help="a grasp JSON of `tune-grasp --out` (default: the mode's chosen grasp)")
    p.add_argument("--trials", type=at_least(1), default=96, help="drawers scored (default 96)")
    p.add_argument("--attempts", type=at_least(1), default=None,
                   help="grasps tried while the hand comes up empty (default: the agent's, "
                        "5 in the free mode)")
    p.add_argument("--touch-grasp", action="store_true",
                   help="the free mode: close, lift and grasp again by touch (the closed loop)")
    _seed_argument(p, "the drawers")
    _workers_argument(p)
    _executor_arguments(p)
    _json_argument(p)


COMMANDS = (
    Command("retrieve", "retrieve an object from the dark drawer by touch", _retrieve_arguments,
            cmd_retrieve, ("video", "video_failures", "video_success")),
    Command("record", "the agent's drawer episodes as a LeRobot dataset", _record_arguments,
            cmd_record, ("out",)),
    Command("tune-grasp", "choose a grasp on training objects", _tune_grasp_arguments,
            cmd_tune_grasp, ("out",)),
    Command("grasp-score", "a grasp's success on drawers of any set's objects",
            _grasp_score_arguments, cmd_grasp_score),
)
