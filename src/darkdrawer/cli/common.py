"""What the commands share: the Command record, the object-set options, tables, JSON, and the
options that several commands take (steps, seed, workers, executor, backend, device).

Importing a command module is light: whatever an option needs from the library (a default, the
names it may take) is imported where the option is added, and only the command that runs has
its options added (cli.build_parser), so that ``--help`` and ``hand`` do not load the rest."""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from darkdrawer.cluster import EXECUTORS
from darkdrawer.devices import DEVICES
from darkdrawer.options import RunOptions

WIDTH = 100  # columns that a table whose last column wraps fits in


@dataclass(frozen=True)
class Command:
    """One command: its name and one-line help, what adds its options, what runs it, and the
    options that name paths it writes (checked writable before it loads its work)."""

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    outputs: tuple[str, ...] = ()


def _set_name(args) -> str:
    """The object set a command names: ``--set``, with ``--count N`` for procedural sets."""
    if getattr(args, "count", None) is None:
        return args.set
    if not (args.set or "").startswith("procedural"):
        raise ValueError("--count applies to the procedural set only (--set procedural)")
    return f"procedural:{args.count}" + (":all" if args.set.endswith(":all") else "")


def _add_set(p, default: str | None = "default") -> None:
    """The --set and --count options."""
    p.add_argument("--set", default=default,
                   help="'default', 'default:same-size', 'procedural[:N][:all]', "
                        "'procedural-val:V', 'shapes:N', 'solids:N', 'blobs:N' (each also "
                        "FAMILY-val:V) or 'folder:PATH'"
                        + (" (default: default)" if default is None else ""))
    p.add_argument("--count", type=at_least(1), default=None,
                   help="number of procedural train objects (with --set procedural)")
    p.add_argument("--decompose", choices=("auto", "coacd", "none"), default="auto",
                   help="a folder set's meshes into convex parts: coacd where concave (auto, "
                        "the default), always, or never (convex hulls)")


def _object_set(args, options: RunOptions):
    """The ObjectSet a command names, a folder's meshes decomposed on this machine's workers."""
    from darkdrawer.objects import load_object_set

    return load_object_set(_set_name(args), decompose=args.decompose,
                           workers=options.local_workers)


def _run_options(args) -> RunOptions:
    """The run-time options a command was given (--workers, --executor, --address, --device,
    --threads, --skip-verify; the defaults for those it does not take), validated."""
    given = {name: getattr(args, name) for name in ("workers", "executor", "address", "device",
                                                    "threads") if hasattr(args, name)}
    if hasattr(args, "skip_verify"):
        given["verify"] = not args.skip_verify
    options = RunOptions(**given)
    options.validate()
    return options


def write_after(path: str | None, text: str) -> int:
    """Write a command's result (text) to ``path`` once it has been shown: exit status 0, or 2
    with one line naming the path when it cannot be written (the result shown stays)."""
    if path is None:
        return 0
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    except OSError as err:
        print(f"darkdrawer: error: could not write {path} ({err.strerror}); the result is shown "
              "above", file=sys.stderr)
        return 2
    print(f"wrote {path}", file=sys.stderr)
    return 0


def _print_json(obj) -> None:
    """``obj`` as indented JSON on stdout."""
    print(json.dumps(obj, indent=2))


def _table(rows: list[list], header: list[str], wrap: bool = False) -> str:
    """``rows`` under ``header`` as a text table, each column as wide as its widest cell; with
    ``wrap``, the last column's text wrapped onto further lines so that every line fits WIDTH."""
    if wrap:
        rows = _wrapped(rows, header)
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def _wrapped(rows: list[list], header: list[str]) -> list[list]:
    """``rows`` with each last cell cut into lines that fit beside the other columns, one row
    per line (the others' cells blank on the following ones)."""
    lead = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header) - 1)]
    room = max(WIDTH - sum(lead) - 2 * len(lead), 20)
    out = []
    for row in rows:
        first, *more = textwrap.wrap(str(row[-1]), room) or [""]
        out += [[*row[:-1], first], *([""] * len(lead) + [line] for line in more)]
    return out


def at_least(minimum: int):
    """An argparse type: an integer >= ``minimum``, refused by the option's name otherwise."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    parse.__name__ = f"integer >= {minimum}"
    return parse


def _overwrite_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace {what} already at --out (never a folder of anything else)")


def _json_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _verify_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skip-verify", action="store_true",
                   help="read stores without checking their chunk checksums and checkpoints "
                        "without checking their digests (a warning says so)")


def _steps_argument(p: argparse.ArgumentParser) -> None:
    from darkdrawer.sim import routine

    p.add_argument("--steps", type=int, default=routine.DEFAULT_STEPS,
                   help=f"control steps per episode (default {routine.DEFAULT_STEPS})")


def _seed_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--seed", type=at_least(0), default=0, help=f"seed of {what} (default 0)")


def _workers_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="parallel workers: physics threads or processes (default: all cores)")


def _executor_arguments(p: argparse.ArgumentParser) -> None:
    """--executor and --address: this machine, or a Ray cluster."""
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local: this machine's cores (default); ray: tasks on a Ray cluster "
                        '(pip install "darkdrawer[ray]")')
    p.add_argument("--address", default=None,
                   help="the Ray cluster (e.g. auto or HOST:6379; default: start a local Ray)")


def _backend_arguments(p: argparse.ArgumentParser) -> None:
    """--backend and --device: the physics engine of generation."""
    from darkdrawer.sim.warp_backend import BACKENDS

    p.add_argument("--backend", choices=BACKENDS, default="c",
                   help="c: MuJoCo's C engine through mujoco.rollout (default); warp: MuJoCo "
                        'Warp, one world per episode (pip install "darkdrawer[gpu]")')
    _device_argument(p, "where the warp backend runs")


def _device_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--device", choices=DEVICES, default="auto",
                   help=f"{what}: auto (CUDA when there is one, the default), cpu or cuda")
