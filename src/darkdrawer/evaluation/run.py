"""One run of a method under the protocol: train, Tables 1 and 3 (and the method's own), save
the checkpoint, write results.json and report.md. The same for every registered method."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from darkdrawer import __version__
from darkdrawer.dataset.store import EpisodeData
from darkdrawer.evaluation.figures import Embedding, QueryExamples
from darkdrawer.evaluation.report import write_report
from darkdrawer.evaluation.retrieval import cross_modal
from darkdrawer.evaluation.select import check_validation, select
from darkdrawer.evaluation.tables import nearest_image_classes, per_class_accuracy, table3
from darkdrawer.jsonio import dumps_json
from darkdrawer.methods.base import Method, Model, chunked, mean_touch
from darkdrawer.methods.checkpoint import save_checkpoint
from darkdrawer.methods.protocol import (
    ProtocolConfig,
    RunSettings,
    check_pool,
    check_unseen_pool,
    class_labels,
    dataset_summary,
    novel_episodes,
    pool_ps,
    pool_summary,
    protocol_splits,
    split_record,
    train_object_ids,
)
from darkdrawer.methods.training import checkpoint_meta, torch_settings

PCA_PER_OBJECT = 100  # novel episodes per object in the report's embedding plot
N_EXAMPLES = 6  # query examples in the report


IMAGE_BASELINE = "image_nearest_neighbour"  # Table 1 from pixels alone


def tables(model: Model, data: EpisodeData, splits: dict[str, np.ndarray], pool: EpisodeData,
           protocol: ProtocolConfig, progress: bool = True) -> dict[str, Any]:
    """Tables 1 and 3 of a trained model with their baselines and breakdowns (JSON-ready).

    "table1" (accuracy from true and predicted touch), "table1_baselines" (the nearest
    training image by pixels), "table1_per_object"; "table3" on the pool's novel objects
    (each row with "per_object" accuracies) and "table3_draws": mean and spread over new
    objects and templates per query ("query") and over one object set per trial ("trial");
    "retrieval": image -> touch and touch -> image over the whole novel gallery in Table 3's
    embedded space (evaluation.retrieval).
    """
    ps = pool_ps(pool, protocol)  # a pool too small for Table 3 refused before any work
    classes = [data.object_names[i] for i in train_object_ids(data)]
    labels = class_labels(data, splits["test"])
    guesses = model.classify(data, splits)
    guesses[IMAGE_BASELINE] = nearest_image_classes(
        data.image[splits["train"]], class_labels(data, splits["train"]),
        data.image[splits["test"]])
    accuracy = {k: float((g == labels).mean()) for k, g in guesses.items()}
    flat, counts = novel_episodes(pool, protocol.n_templates)
    names = pool_summary(pool, protocol.n_templates, None, False)["objects"]
    spaces = model.table3_spaces(pool, flat)
    touch_emb, image_emb = spaces["embedded"]
    draws = {}
    for draw in dict.fromkeys((protocol.draw, "query", "trial")):
        draws[draw] = table3(spaces, counts, ps=ps,
                             n_trials=protocol.n_trials, n_queries=protocol.n_queries,
                             n_templates=protocol.n_templates, k=protocol.k, seed=protocol.seed,
                             draw=draw, progress=progress and draw == protocol.draw)
    t3 = draws[protocol.draw]
    for row in t3.values():
        row["per_object"] = {s: dict(zip(names, v, strict=True))
                             for s, v in row["per_object"].items()}
    return {
        "table1": {k: accuracy[k] for k in ("ground_truth_haptics", "predicted_haptics")},
        "table1_baselines": {IMAGE_BASELINE: accuracy[IMAGE_BASELINE]},
        "table1_per_object": {k: per_class_accuracy(g, labels, classes)
                              for k, g in guesses.items()},
        "table3": t3,
        "table3_draws": {draw: {p: {s: row[s] for s in spaces} for p, row in rows.items()}
                         for draw, rows in draws.items()},
        "retrieval": {"space": "embedded",
                      **cross_modal(image_emb, touch_emb, np.repeat(np.arange(len(counts)), counts),
                                    seed=protocol.seed)},
    }


def run_method(method: Method, data: EpisodeData, out_dir: str | os.PathLike,
               settings: RunSettings | None = None, *, protocol: ProtocolConfig | None = None,
               novel: EpisodeData | None = None, train_set: str | None = None,
               novel_set: str | None = None, select_on: EpisodeData | None = None,
               select_set: str | None = None, progress: bool = True,
               figures: bool = True) -> dict[str, Any]:
    """Train ``method`` on the train objects of ``data``, run its tables (Table 3 on the novel
    objects of ``novel`` when given, else of ``data``), write checkpoint/, results.json and
    report.md (with its PNG figures unless ``figures`` is False) into ``out_dir``; the results
    (JSON types).

    With ``select_on`` (a validation pool, named ``select_set``), the method's settings are
    first chosen on that pool's objects over its declared grid (evaluation.select); Table 3 on
    the novel pool then runs once, with the chosen model.
    """
    settings = settings or RunSettings()
    settings.validate()
    protocol = protocol or ProtocolConfig()
    if settings.quick:
        protocol = protocol.quick()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    pool = check_pool(data, novel)
    pool_ps(pool, protocol)  # fail before training if the pool cannot fill Table 3
    splits = protocol_splits(data, protocol, method.description.label_free)
    record = split_record(data, splits)
    check_unseen_pool(record, pool, protocol.n_templates, "Table 3's novel pool")
    selection = None
    with torch_settings(settings.threads, settings.device):
        if select_on is None:
            model, histories = method.train(data, splits, settings, progress)
        else:
            val = check_validation(data, select_on, record, pool, protocol.n_templates)
            method, model, histories, selection = select(method, data, splits, val, settings,
                                                         protocol, select_set, progress)
    timing = {"train": time.perf_counter() - clock}
    mark = time.perf_counter()
    with torch_settings(settings.threads):
        results = tables(model, data, splits, pool, protocol, progress)
        extra, extra_histories = method.extra_results(model, data, splits, settings, protocol,
                                                      progress)
        artifacts = report_artifacts(model, data, splits, pool, protocol.seed) if figures else {}
    timing["evaluate"] = time.perf_counter() - mark
    histories.update(extra_histories)
    ckpt = save_checkpoint(out_dir / "checkpoint", method.name, model.f1, model.f2,
                           checkpoint_meta(data, record, protocol=asdict(protocol), **model.config))
    n_classes = len(train_object_ids(data))
    results.update(extra)
    results.update(
        method=method.name,
        description=asdict(method.description),
        chance={"table1": 1.0 / n_classes, **extra.get("chance", {})},
        training={name: summary(h) for name, h in histories.items()},
        config={"method": method.name, "quick": settings.quick, "settings": asdict(settings),
                **model.config, "protocol": asdict(protocol),
                "package_version": __version__},
        dataset={**dataset_summary(data, splits), "object_set": train_set},
        novel_pool=pool_summary(pool, protocol.n_templates, novel_set, novel is not None),
        checkpoint=str(ckpt))
    if selection is not None:
        results["selection"] = selection
    results = finish_results(results, timing, clock, out_dir)
    write_report(results, out_dir, histories, figures=figures, **artifacts)
    return results


def finish_results(results: dict[str, Any], timing: dict[str, float], clock: float,
                   out_dir: Path) -> dict[str, Any]:
    """Add timings (s since ``clock``) and the methods row, write results.json; JSON-typed copy."""
    timing["total"] = time.perf_counter() - clock
    results["timing_seconds"] = timing
    results["methods"] = {results["method"]: method_row(results)}
    text = dumps_json(results)
    (Path(out_dir) / "results.json").write_text(text + "\n")
    return json.loads(text)  # JSON types only (lists, not tuples): equal to the file


def summary(hist: dict[str, Any]) -> dict[str, Any]:
    """The few numbers of a training history that results.json keeps."""
    keys = ("best_epoch", "best_val_loss", "epochs_run", "stopped_early", "seconds")
    out = {k: hist[k] for k in keys if k in hist}
    if hist.get("val_acc"):
        out["best_val_acc"] = hist["val_acc"][hist["best_epoch"] - 1]
    if hist.get("epoch_seconds"):
        out["seconds_per_epoch"] = float(np.mean(hist["epoch_seconds"]))
    if hist.get("train_loss"):
        out["final_train_loss"] = hist["train_loss"][-1]
    return out


def method_row(results: dict[str, Any]) -> dict[str, Any]:
    """One row of the "methods" table of results: Tables 1 and 3 and what the run trained on."""
    ds = results.get("dataset", {})
    return {
        "table1": results["table1"],
        "table3": {p: {k: v for k, v in row.items() if k not in ("trials", "per_object")}
                   for p, row in results["table3"].items()},
        "train_set": ds.get("object_set"),
        "n_train_objects": len(ds.get("train_objects", [])),
        "n_train_episodes": ds.get("split_sizes", {}).get("train"),
        "novel_pool": results.get("novel_pool", {}).get("name"),
        "retrieval": results.get("retrieval"),
        "seconds": results.get("timing_seconds", {}).get("total"),
    }


def report_artifacts(model: Model, data: EpisodeData, splits: dict[str, np.ndarray],
                     pool: EpisodeData, seed: int) -> dict[str, Any]:
    """Arrays for the report's plots: touch embeddings of the pool's novel objects and a few
    query examples (test poses and novel episodes) with true and predicted touch."""
    rng = np.random.default_rng([seed, 7])
    novel = [i for i, s in enumerate(pool.object_splits) if s == "novel"]
    picked = [rng.permutation(np.flatnonzero(pool.object == o))[:PCA_PER_OBJECT] for o in novel]
    rows = np.concatenate(picked).astype(np.int64) if picked else np.zeros(0, np.int64)
    embedding = Embedding(features=chunked(model.embed_touch, pool.touch[rows]),
                          labels=pool.object[rows],
                          names=tuple(pool.object_names)) if len(rows) else None
    test = rng.choice(splits["test"], size=min(N_EXAMPLES // 2, len(splits["test"])),
                      replace=False)
    novel_rows = rng.choice(rows, size=min(N_EXAMPLES - len(test), len(rows)), replace=False)
    images = np.concatenate([data.image[test], pool.image[novel_rows]])
    truth = np.concatenate([mean_touch(data.touch[test]), mean_touch(pool.touch[novel_rows])])
    titles = tuple(f"{d.object_names[d.object[i]]} ({d.object_splits[d.object[i]]})"
                   for d, idx in ((data, test), (pool, novel_rows)) for i in idx)
    examples = QueryExamples(images=images, true_touch=truth,
                             predicted_touch=model.predict_touch(images), titles=titles,
                             sensor_names=tuple(data.sensor_names))
    return {"embedding": embedding, "examples": examples}
