"""The ``bench`` command: generation and env speed against MuJoCo's own limits."""

from __future__ import annotations

import argparse

from darkdrawer.cli.common import (
    Command,
    _add_set,
    _backend_arguments,
    _executor_arguments,
    _json_argument,
    _print_json,
    _run_options,
    _set_name,
    _steps_argument,
    _workers_argument,
)


def cmd_bench(args) -> int:
    """`darkdrawer bench`: generation and env speed against MuJoCo's limits; exit status."""
    from darkdrawer.bench import bench

    result = bench(_set_name(args), episodes=args.episodes, steps=args.steps,
                   decompose=args.decompose, env_steps=args.env_steps, backend=args.backend,
                   rounds=args.rounds, vector_envs=args.vector_envs,
                   options=_run_options(args))
    if args.json:
        _print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:26s} {value}")
    return 0


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    _add_set(p)
    p.add_argument("--episodes", type=int, default=20, help="episodes per object")
    p.add_argument("--env-steps", type=int, default=5000,
                   help="random-action steps per Gymnasium env (0: skip the envs; default 5000)")
    p.add_argument("--vector-envs", type=int, default=2, metavar="N",
                   help="copies in gymnasium.make_vec (sync and async) against N single envs "
                        "(0: skip; default 2)")
    p.add_argument("--rounds", type=int, default=3,
                   help="rounds in which the compared runs take turns (default 3)")
    _steps_argument(p)
    _workers_argument(p)
    _executor_arguments(p)
    _backend_arguments(p)
    _json_argument(p)


COMMANDS = (
    Command("bench", "generation and env speed against MuJoCo's own limits, in one run",
            _bench_arguments, cmd_bench),
)
