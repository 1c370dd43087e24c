"""Settings chosen without the test objects: each method's declared grid, scored on a
validation pool of held-out objects (e.g. "procedural-val"), never on Table 3's novel pool."""

from __future__ import annotations

import copy
import itertools
from typing import Any

import numpy as np

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.evaluation.tables import table3
from darkdrawer.methods.base import Method, Model
from darkdrawer.methods.protocol import (
    ProtocolConfig,
    RunSettings,
    check_pool,
    check_unseen_pool,
    novel_episodes,
    pool_objects,
    pool_ps,
    pool_summary,
    shared_objects,
)
from darkdrawer.methods.training import torch_settings

SCORE = "embedded"  # the space a candidate is scored in: Table 3's, mean over the pool's p


def candidates(method: Method) -> list[dict[str, Any]]:
    """Every point of the method's declared grid (one empty point when it declares none)."""
    names = [name for name, _ in method.search_space]
    return [dict(zip(names, values, strict=True))
            for values in itertools.product(*(v for _, v in method.search_space))]


def _value(text: str) -> Any:
    """A grid value from the command line: an int, else a float, else the text itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def with_grid(method: Method, specs: list[str]) -> Method:
    """``method`` searching the axes ``specs`` ("name=v1,v2", e.g. "steps=420,840") in place of
    its declared axes of the same name, beside the others (ValueError for a bad axis)."""
    axes = dict(method.search_space)
    for spec in specs:
        name, sep, values = spec.partition("=")
        if not sep or not name or not values:
            raise ValueError(f"a grid axis is NAME=V1[,V2...], got {spec!r}")
        axes[name.strip()] = tuple(_value(v.strip()) for v in values.split(","))
    out = copy.copy(method)
    out.search_space = tuple(axes.items())
    for point in candidates(out):
        try:
            method.variant(point)
        except TypeError as err:  # a name the method's settings do not have
            raise ValueError(f"method {method.name!r} has no setting among {sorted(point)}: "
                             f"{err}") from None
    return out


def check_validation(data: EpisodeData, val: EpisodeData, record: dict[str, Any],
                     test: EpisodeData, n_templates: int) -> EpisodeData:
    """``val`` if it is a usable validation pool: same sensors and hand, novel objects none of
    which is a test object or a training object of the split ``record``, nor holds one of its
    training episodes (ValueError or LeakageError); objects compared by content hash, else
    name."""
    val = check_pool(data, val)
    check_unseen_pool(record, val, n_templates, "the validation pool")
    shared = shared_objects(*pool_objects(val), *pool_objects(test))
    if shared:
        raise ValueError(f"the validation pool holds test objects ({', '.join(sorted(shared))}); "
                         "choose settings on objects the test never sees, e.g. procedural-val")
    return val


def validation_score(model: Model, val: EpisodeData, protocol: ProtocolConfig,
                     threads: int) -> dict[str, Any]:
    """Table 3 of ``model`` on the validation pool: embedded accuracy by p and their mean."""
    flat, counts = novel_episodes(val, protocol.n_templates)
    with torch_settings(threads):
        rows = table3(model.table3_spaces(val, flat), counts, ps=pool_ps(val, protocol),
                      n_trials=protocol.n_trials, n_queries=protocol.n_queries,
                      n_templates=protocol.n_templates, k=protocol.k, seed=protocol.seed,
                      draw=protocol.draw, progress=False)
    by_p = {p: row[SCORE][0] for p, row in rows.items()}
    return {"score": float(np.mean(list(by_p.values()))), "table3": by_p}


def select(method: Method, data: EpisodeData, splits: dict[str, np.ndarray], val: EpisodeData,
           settings: RunSettings, protocol: ProtocolConfig, val_name: str | None = None,
           progress: bool = True) -> tuple[Method, Model, dict[str, dict], dict[str, Any]]:
    """Train every candidate of the grid on ``splits``, score each on the validation pool
    (named ``val_name``): the best variant, its trained model and histories, and the record
    of the search."""
    rows, best = [], None
    for overrides in candidates(method):
        variant = method.variant(overrides)
        model, histories = variant.train(data, splits, settings, progress)
        rows.append({"settings": overrides,
                     **validation_score(model, val, protocol, settings.threads)})
        if best is None or rows[-1]["score"] > best[0]["score"]:
            best = (rows[-1], variant, model, histories)
    chosen, variant, model, histories = best
    record = {"space": SCORE, "grid": [{"setting": n, "values": list(v)}
                                       for n, v in method.search_space],
              "candidates": rows, "chosen": chosen["settings"], "score": chosen["score"],
              "validation_pool": pool_summary(val, protocol.n_templates, val_name, True)}
    return variant, model, histories, record
