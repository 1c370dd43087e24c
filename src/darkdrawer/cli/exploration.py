"""The learned-exploration commands: ``explore-train`` and ``explore-eval``."""

from __future__ import annotations

import argparse
from dataclasses import replace

from darkdrawer.cli.common import (
    Command,
    _overwrite_argument,
    _seed_argument,
    _workers_argument,
    at_least,
)

SCENE_HELP = "free: the object lies as it fell in the drawer (default); clamped: the dataset's"


def cmd_explore_train(args) -> int:
    """`darkdrawer explore-train`: train (or resume) a learned exploration; exit status."""
    from darkdrawer.exploration import learned, training

    cfg = learned.ExploreTrainConfig(scene=args.scene, seed=args.seed)
    if args.quick:
        cfg = learned.quick(cfg)
    overrides = {k: v for k, v in (("timesteps", args.timesteps), ("budget", args.budget),
                                   ("object_set", args.objects), ("n_envs", args.envs),
                                   ("primitive_steps", args.primitive_steps))
                 if v is not None}
    workers = 1 if args.quick and args.workers is None else args.workers  # no spawn: seconds
    figures = training.train(args.out, replace(cfg, **overrides), overwrite=args.overwrite,
                             workers=workers)
    seconds = sum(s["seconds"] for s in figures["sessions"])
    print(f"run: {args.out} ({figures['timesteps']} primitives of PPO in {seconds:.0f} s over "
          f"{len(figures['sessions'])} session(s))")
    return 0


def _explore_train_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="the run folder, e.g. runs/explore (an "
                                                "interrupted run there resumes)")
    p.add_argument("--scene", choices=("free", "clamped"), default="free", help=SCENE_HELP)
    p.add_argument("--timesteps", type=at_least(1), default=None,
                   help="primitives to train on (default 60000; --quick: 64)")
    p.add_argument("--budget", type=at_least(1), default=None,
                   help="control steps an episode (default 150: six primitives)")
    p.add_argument("--objects", default=None,
                   help="training shapes, an object set whose train split is used (default "
                        "procedural:300; never the novel objects)")
    p.add_argument("--primitive-steps", type=at_least(1), default=None,
                   help="control steps a grid primitive takes (default 25)")
    p.add_argument("--envs", type=at_least(1), default=None,
                   help="envs PPO steps at once, one process each when more than one "
                        "(default 2)")
    p.add_argument("--quick", action="store_true", help="the small profile: seconds")
    _overwrite_argument(p, "an exploration run of other settings")
    _workers_argument(p)
    _seed_argument(p, "the reward's explorations, the classifier and PPO")


def cmd_explore_eval(args) -> int:
    """`darkdrawer explore-eval`: touch-query and image-query identification of the routine,
    random primitives and a learned run, at matched budgets; exit status."""
    from darkdrawer.exploration import evaluate, learned, rollouts
    from darkdrawer.sim import primitives

    cfg = evaluate.QUICK if args.quick else evaluate.ExploreEvalConfig()
    overrides = {k: v for k, v in (("budgets", args.budgets and tuple(args.budgets)),
                                   ("drawers", args.drawers)) if v is not None}
    if args.objects == "test" or not args.quick:
        overrides["eval_set"], overrides["eval_split"] = evaluate.POOLS[args.objects]
    cfg = replace(cfg, scene=args.scene, seed=args.seed, image_query=args.image_query,
                  **overrides)
    runs = [rollouts.PolicySpec("learned", run) for run in args.checkpoint]
    lengths = dict.fromkeys([primitives.PRIMITIVE_STEPS, *(
        learned.LearnedPolicy.config(run).primitive_steps for run in args.checkpoint)])
    specs = [rollouts.PolicySpec("routine"),  # random primitives of each learned run's length
             *(rollouts.PolicySpec("random", primitive_steps=n) for n in lengths), *runs]
    workers = 1 if args.quick and args.workers is None else args.workers  # no spawn: seconds
    results = evaluate.evaluate(args.out, specs, cfg, workers=workers)
    print(evaluate.table(results), end="")
    print(f"results: {args.out}/results.json, table.md, identification.png")
    if args.video and args.checkpoint:
        from darkdrawer.exploration.film import film

        video = film(args.checkpoint[0], f"{args.out}/video.mp4", obj=args.video,
                     object_set=cfg.eval_set, seed=args.seed)
        print(f"video: {video} (the routine left, {args.checkpoint[0]} right)")
    return 0


def _explore_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", action="append", default=[],
                   help="a learned run folder (explore-train's --out); repeat for several")
    p.add_argument("--out", required=True, help="the results folder (explorations are kept "
                                                "there and reused)")
    p.add_argument("--scene", choices=("free", "clamped"), default="free", help=SCENE_HELP)
    p.add_argument("--objects", choices=("validation", "test"), default="validation",
                   help="validation: procedural-val:40, where choices are made (default); "
                        "test: the 14 novel objects, run once")
    p.add_argument("--budgets", type=at_least(1), nargs="+", default=None,
                   help="control steps an exploration (default 150 500)")
    p.add_argument("--drawers", type=at_least(1), default=None,
                   help="draws of p candidates a cell (default 200)")
    p.add_argument("--no-image-query", dest="image_query", action="store_false",
                   help="the touch query alone (no image encoder trained, no images rendered)")
    p.add_argument("--video", default=None, metavar="OBJECT",
                   help="also film OBJECT of the pool explored by the routine and the first "
                        "--checkpoint side by side (out/video.mp4)")
    p.add_argument("--quick", action="store_true",
                   help="the small profile (procedural-val:6 unless --objects test): seconds")
    _workers_argument(p)
    _seed_argument(p, "the explorations and the draws")


COMMANDS = (
    Command("explore-train", "train a learned exploration policy (PPO over primitives)",
            _explore_train_arguments, cmd_explore_train, ("out",)),
    Command("explore-eval", "identification by the routine, random and learned explorations",
            _explore_eval_arguments, cmd_explore_eval, ("out",)),
)
