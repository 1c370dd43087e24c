"""The experiment commands: ``methods``, ``reproduce``, ``train``, ``evaluate``."""

from __future__ import annotations

import argparse
from pathlib import Path

from darkdrawer import artefacts
from darkdrawer.cli.common import (
    Command,
    _add_set,
    _device_argument,
    _executor_arguments,
    _json_argument,
    _overwrite_argument,
    _print_json,
    _run_options,
    _seed_argument,
    _set_name,
    _table,
    _verify_argument,
    _workers_argument,
    write_after,
)
from darkdrawer.options import TORCH_THREADS

METHOD_HELP = "a registered method (`darkdrawer methods` lists them; default: the paper's)"


def _novel_arguments(p: argparse.ArgumentParser) -> None:
    """--novel-set / --novel-data: Table 3's novel pool from another object set or store."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--novel-set", default=None,
                       help="novel pool from an object set, e.g. folder:PATH (its store is "
                            "generated when missing, every object novel)")
    group.add_argument("--novel-data", default=None,
                       help="novel pool from a dataset store, e.g. data/default.zarr")


def _threads_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=TORCH_THREADS,
                   help=f"torch threads (default {TORCH_THREADS}; 1 is faster on a busy "
                        "machine; weights are deterministic for a given seed and thread count)")


def _quick_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true",
                   help="the small profile (a few epochs, fewer Table 3 trials): minutes")


def cmd_methods(args) -> int:
    """`darkdrawer methods`: the registered methods; exit status."""
    from darkdrawer.methods.registry import DEFAULT_METHOD, METHODS

    rows = [{"name": name, "default": name == DEFAULT_METHOD, "kind": m.description.kind,
             "label_free": m.description.label_free, "summary": m.description.summary}
            for name, m in METHODS.items()]
    if args.json:
        _print_json(rows)
        return 0
    print(_table([[r["name"] + (" (default)" if r["default"] else ""), r["kind"],
                   "yes" if r["label_free"] else "no", r["summary"]] for r in rows],
                 ["method", "kind", "label-free", "summary"], wrap=True))
    return 0


def _methods_arguments(p: argparse.ArgumentParser) -> None:
    _json_argument(p)


def cmd_models(args) -> int:
    """`darkdrawer models`: the trained models shipped with the package; exit status."""
    from darkdrawer import shipped

    rows = [{"name": name, "method": card["method"], "mode": card["mode"],
             "default": card.get("best_for") == card["mode"], "figures": card["figures"],
             "trained_with": card["trained_with"], "size_bytes": shipped.size_bytes(name)}
            for name, card in shipped.cards().items()]
    if args.json:
        _print_json(rows)
        return 0

    def table3(row) -> str:
        found = row["figures"].get("table3", {})
        return " / ".join(f"{found[p]:.3f}" for p in ("2", "3", "5") if p in found) or "-"

    def drawer(row) -> str:
        found = row["figures"].get("drawer", {})
        if not found:
            return "-"
        lo, hi = found["interval"]
        return f"{found['overall_success']:.3f} [{lo:.2f}, {hi:.2f}]"

    print(_table([[r["name"] + (" (default)" if r["default"] else ""), r["method"], r["mode"],
                   table3(r), drawer(r), f"{r['size_bytes'] / 2**20:.1f} MiB"] for r in rows],
                 ["model", "method", "mode", "Table 3 p=2/3/5", "drawer p=3 [95 %]", "size"]))
    print(f"\nuse one by name: `--checkpoint NAME`, darkdrawer.load_model(NAME); the drawer's "
          f"default in each mode is marked; `--checkpoint {shipped.BASELINE}` is the baseline")
    return 0


def _models_arguments(p: argparse.ArgumentParser) -> None:
    _json_argument(p)


def cmd_reproduce(args) -> int:
    """`darkdrawer reproduce`: dataset, training, tables and report; exit status."""
    from darkdrawer.evaluation.report import format_tables
    from darkdrawer.methods.registry import DEFAULT_METHOD
    from darkdrawer.pipeline import reproduce

    results = reproduce(Path(args.out), object_set=_set_name(args),
                        method=args.method or DEFAULT_METHOD, data_path=args.data,
                        seed=args.seed, quick=args.quick, novel_set=args.novel_set,
                        novel_data=args.novel_data, select_on=args.select_on,
                        decompose=args.decompose, grid=args.grid, options=_run_options(args),
                        overwrite=args.overwrite, figures=not args.no_figures)
    print(format_tables(results))
    print(f"\nreport: {Path(args.out) / 'report.md'}")
    return 0


def _reproduce_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="run folder: checkpoint, results.json, report")
    _overwrite_argument(p, "a run of other methods, profile or seed")
    _add_set(p, default=None)
    _quick_argument(p)
    p.add_argument("--method", default=None,
                   help=f"{METHOD_HELP}; a comma-separated list or 'all' compares them (one "
                        "folder each)")
    p.add_argument("--data", default=None,
                   help="dataset store (default data/<set>.zarr); generated when missing only "
                        "if --set says what to generate")
    p.add_argument("--select-on", default=None,
                   help="a store of validation objects (e.g. generated from procedural-val): "
                        "each method's declared settings are chosen there first, never on "
                        "the test objects")
    p.add_argument("--grid", action="append", default=None, metavar="NAME=V1,V2",
                   help="with --select-on: search these values of a setting (e.g. "
                        "steps=420,840) instead of the method's declared ones (repeatable)")
    _novel_arguments(p)
    p.add_argument("--no-figures", action="store_true",
                   help="the tables and report without the PNG figures, for sweeps (drawing "
                        "them takes 2-4 s a method)")
    _threads_argument(p)
    _workers_argument(p)
    _executor_arguments(p)
    _verify_argument(p)
    _device_argument(p, "where the networks train")
    _seed_argument(p, "the dataset, the splits and the training")


def cmd_train(args) -> int:
    """`darkdrawer train`: train a method and save its checkpoint; exit status."""
    from darkdrawer.methods.registry import DEFAULT_METHOD
    from darkdrawer.pipeline import train

    path = train(args.data, Path(args.out), method=args.method or DEFAULT_METHOD,
                 seed=args.seed, quick=args.quick, options=_run_options(args),
                 overwrite=args.overwrite)
    print(f"checkpoint: {path}")
    return 0


def _train_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="the store, e.g. data/default.zarr")
    p.add_argument("--out", required=True, help="checkpoint directory")
    _overwrite_argument(p, "a checkpoint of another method, object set or seed")
    p.add_argument("--method", default=None, help=METHOD_HELP)
    _threads_argument(p)
    _quick_argument(p)
    _verify_argument(p)
    _device_argument(p, "where the networks train")
    _seed_argument(p, "the splits and the training")


def cmd_evaluate(args) -> int:
    """`darkdrawer evaluate`: Tables 1 and 3 of a checkpoint; exit status."""
    from darkdrawer.jsonio import dumps_json
    from darkdrawer.pipeline import evaluate

    if args.out:
        artefacts.claim(args.out, artefacts.JSON)
    results = evaluate(args.data, Path(args.checkpoint), quick=args.quick,
                       method=args.method, novel_set=args.novel_set, novel_data=args.novel_data,
                       seed=args.seed, options=_run_options(args))
    text = dumps_json(results)
    print(text)
    return write_after(args.out, text)


def _evaluate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True,
                   help="the store the checkpoint was trained on (its test poses: Table 1)")
    p.add_argument("--checkpoint", required=True,
                   help="a checkpoint directory, the run folder holding one, or a shipped "
                        "model's name (`darkdrawer models`)")
    p.add_argument("--out", default=None, help="write the results JSON here")
    p.add_argument("--method", default=None, help="refuse a checkpoint of another method")
    _novel_arguments(p)
    p.add_argument("--quick", action="store_true", help="fewer Table 3 trials and queries")
    _seed_argument(p, "a --novel-set store generated when missing; the splits are the "
                      "checkpoint's own")
    _threads_argument(p)
    _verify_argument(p)
    _device_argument(p, "where the networks run")


COMMANDS = (
    Command("methods", "the registered methods", _methods_arguments, cmd_methods),
    Command("models", "the trained models shipped with the package", _models_arguments,
            cmd_models),
    Command("reproduce", "the paper's three experiments, end to end", _reproduce_arguments,
            cmd_reproduce, ("out",)),
    Command("train", "train a method's networks on a dataset store", _train_arguments,
            cmd_train, ("out",)),
    Command("evaluate", "Tables 1 and 3 of a checkpoint on a dataset store",
            _evaluate_arguments, cmd_evaluate, ("out",)),
)
