"""The one registry of methods, and the loader that turns a checkpoint into a trained model.

Add a method by appending its ``Method`` object to ``METHODS``: every command, the report, the
drawer and the contract test (tests/test_method_contract.py) then serve it.
"""

from __future__ import annotations

import os

from darkdrawer.methods import embedding, paper
from darkdrawer.methods.base import Method, Model
from darkdrawer.methods.checkpoint import CheckpointError, checkpoint_dir, load_weights, read_config
from darkdrawer.sim import hand

METHODS: dict[str, Method] = {m.name: m for m in (paper.METHOD, *embedding.METHODS)}
DEFAULT_METHOD = paper.METHOD.name  # the paper's method, the baseline


def get_method(name: str) -> Method:
    """The registered method ``name`` (KeyError naming the known ones)."""
    try:
        return METHODS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; known: {', '.join(METHODS)}") from None


def parse_methods(spec: str) -> list[Method]:
    """Methods from "NAME", "a,b,c" or "all" (every registered method, the baseline first)."""
    names = list(METHODS) if spec.strip() == "all" else [
        n.strip() for n in spec.split(",") if n.strip()]
    unknown = [n for n in names if n not in METHODS]
    if unknown or not names:
        raise KeyError(f"unknown method {', '.join(unknown) or repr(spec)}; known: "
                       f"{', '.join(METHODS)} (or 'all', or a comma-separated list)")
    return [METHODS[n] for n in dict.fromkeys(names)]


def load_model(path: str | os.PathLike, *, method: str | None = None,
               object_set_hash: str | None = None, hand_hash: str | None = None,
               sensor_names: list[str] | None = None) -> Model:
    """A trained model from a checkpoint directory or the run folder holding it (eval mode).

    Refuses (CheckpointError) a checkpoint of another method than ``method``, of other touch
    sensors or another hand layout (by default this package's), or of another object set than
    ``object_set_hash`` when given.
    """
    directory = checkpoint_dir(path)
    config = read_config(
        directory, expect_method=method, expect_object_set_hash=object_set_hash,
        expect_sensor_names=list(sensor_names or hand.TOUCH_SENSORS),
        expect_hand_hash=hand_hash or hand.hand_hash())
    try:
        found = get_method(config.get("method"))
    except KeyError as err:
        raise CheckpointError(f"checkpoint {directory}: {err.args[0]}") from None
    model = found.build(config, directory)
    load_weights(directory, config, model.f1, model.f2)
    model.checkpoint = {**config, "directory": str(directory)}
    return model
