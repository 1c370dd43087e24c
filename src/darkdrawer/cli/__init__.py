"""The ``darkdrawer`` command line: each command parses its arguments and calls the library.

One module per group of commands (data, bench, experiments, drawer), each holding its commands'
handlers beside the options they take; common holds what they share."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Container
from pathlib import Path

import darkdrawer  # noqa: F401  (chooses the GL backend before mujoco is imported)
from darkdrawer import artefacts
from darkdrawer.cli import bench, data, drawer, experiments, exploration
from darkdrawer.dataset.location import normalize

# in the order `darkdrawer --help` lists them
GROUPS = (data, bench, experiments, drawer, exploration)


def build_parser(only: Container[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of every command; with ``only``, the options of those commands alone
    (the others keep their names and help), so that what the rest import stays unloaded."""
    parser = argparse.ArgumentParser(prog="darkdrawer", description=darkdrawer.__doc__)
    parser.add_argument("--version", action="version", version=darkdrawer.__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        for command in group.COMMANDS:
            p = sub.add_parser(command.name, help=command.help)
            if only is None or command.name in only:
                command.arguments(p)
            p.set_defaults(func=command.run, outputs=command.outputs)
    return parser


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse (OutputError) a local output path of the command that cannot be written, before
    the command loads what its work needs (a URL's checks are its store's own)."""
    for name in args.outputs:
        where = getattr(args, name)
        if where is not None and isinstance(where := normalize(where), Path):
            artefacts.writable(where)


def _one_line_warning(message, category, *_args, **_kwargs) -> str:
    return f"darkdrawer: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``darkdrawer`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    command = [a for a in argv if not a.startswith("-")][:1]  # top-level options take no value
    args = build_parser(only=command).parse_args(argv)
    warnings.formatwarning = _one_line_warning
    try:
        _check_outputs(args)
        return args.func(args)
    except BrokenPipeError:  # output piped into e.g. `head`
        return 0
    except (ValueError, KeyError, FileNotFoundError, FileExistsError, RuntimeError,
            ImportError) as err:  # ImportError: an optional extra, named with its install line
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"darkdrawer {args.command}: error: {message}", file=sys.stderr)
        return 2
