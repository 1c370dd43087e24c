"""Report of a run: the three tables beside the paper's numbers, as text and as report.md
(its figures: darkdrawer.evaluation.figures)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from darkdrawer.evaluation.figures import FIGURES, Embedding, QueryExamples, write_figures
from darkdrawer.evaluation.published import PAPER
from darkdrawer.evaluation.retrieval import DIRECTIONS, KS


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _pm(pair: Any) -> str:
    return f"{100 * pair[0]:.1f} ± {100 * pair[1]:.1f}%"


def _span(pair: Any) -> str:
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}]%" if pair else "-"


def _rows(results: dict[str, Any]) -> dict[str, list[list[str]]]:
    """Each table as rows of strings, header first."""
    k = (len(results.get("confusion", {}).get("classes", []))
         or len(results.get("dataset", {}).get("train_objects", [])) or PAPER["n_train_objects"])
    t1 = results["table1"]
    paper_chance = 1 / PAPER["n_train_objects"]
    tables = {
        "table1": [["Inputs", "this run", "paper"],
                   ["Ground truth haptics", f"{t1['ground_truth_haptics']:.2f}",
                    f"{PAPER['table1']['ground_truth_haptics']:.2f}"],
                   ["Predicted haptics", f"{t1['predicted_haptics']:.2f}",
                    f"{PAPER['table1']['predicted_haptics']:.2f}"],
                   *([["Image only: nearest training image (pixels)",
                       f"{results['table1_baselines']['image_nearest_neighbour']:.2f}", "-"]]
                     if "table1_baselines" in results else []),
                   [f"chance (1/K, K={k} / 11)", f"{1 / k:.2f}", f"{paper_chance:.2f}"]],
        "table2": [["Episode length", "steps used", "this run", "paper"]],
        "table3": [["# objects", "raw (this run)", "raw (paper)", "embedded (this run)",
                    "embedded: 95 % over object sets", "embedded (paper)",
                    "embedded, one object set per trial", "touch query (ceiling)", "chance"]],
    }
    steps = results.get("table2_steps", {})
    if "table2" not in results:  # an embedding method: no Table 2
        del tables["table2"]
    for length, acc in results.get("table2", {}).items():
        paper = PAPER["table2"].get(length)
        tables["table2"].append([length, str(steps.get(length, length)), _pct(acc),
                                 _pct(paper) if paper is not None else "-"])
    if "table2" in tables:
        tables["table2"].append([f"chance (1/K, K={k} / 11)", "", _pct(1 / k),
                                 _pct(paper_chance)])
    per_set = results.get("table3_draws", {}).get("trial", {})
    for p, row in results["table3"].items():
        paper = PAPER["table3"].get(p, {})
        tables["table3"].append([p, _pm(row["raw"]), _pm(paper["raw"]) if paper else "-",
                                 _pm(row["embedded"]),
                                 _span(row.get("interval", {}).get("embedded")),
                                 _pm(paper["embedded"]) if paper else "-",
                                 _pm(per_set[p]["embedded"]) if p in per_set else "-",
                                 _pm(row["touch_to_touch"]) if "touch_to_touch" in row else "-",
                                 _pct(row["chance"])])
    return tables


RETRIEVAL_METRICS = ("map", *(f"recall@{k}" for k in KS))
RETRIEVAL_HEADS = ("mAP", *(f"R@{k}" for k in KS))
ARROWS = {"image_to_touch": "image -> touch", "touch_to_image": "touch -> image"}


def retrieval_rows(retrieval: dict[str, Any]) -> list[list[str]]:
    """The retrieval table of a run: each direction's mAP and Recall@K with their intervals
    over object sets, and chance; header first."""
    rows = [["direction", *(f"{h} [95% over objects]" for h in RETRIEVAL_HEADS),
             *(f"{h} chance" for h in RETRIEVAL_HEADS)]]
    for d in DIRECTIONS:
        r = retrieval[d]
        rows.append([ARROWS[d],
                     *(f"{_pct(r[m])} [{100 * r['interval'][m][0]:.1f}, "
                       f"{100 * r['interval'][m][1]:.1f}]" for m in RETRIEVAL_METRICS),
                     *(_pct(r["chance"][m]) for m in RETRIEVAL_METRICS)])
    return rows


def retrieval_methods_rows(methods: dict[str, dict[str, Any]]) -> list[list[str]]:
    """Retrieval of each method (both directions), the paper and chance; header first."""
    header = ["method", *(f"{ARROWS[d]} {h}" for d in DIRECTIONS for h in RETRIEVAL_HEADS)]
    rows, chance = [header], None
    for name, row in methods.items():
        r = row.get("retrieval")
        if r:
            chance = chance or r
            rows.append([name, *(_pct(r[d][m]) for d in DIRECTIONS for m in RETRIEVAL_METRICS)])
    if chance is None:
        return []
    return rows + [["paper (published)", *("not reported",) * (len(header) - 1)],
                   ["chance", *(_pct(chance[d]["chance"][m]) for d in DIRECTIONS
                                for m in RETRIEVAL_METRICS)]]


RETRIEVAL_NOTE = (
    "Retrieval over the whole novel gallery, ObjectFolder's cross-sensory retrieval: every "
    "novel episode's image (or touch) a query, every novel episode's touch (or image) the "
    "gallery, a hit an item of the query's object (its own episode included), ranked by "
    "Table 3's distance in the embedded space; mAP the mean over queries of average precision, "
    "R@K the share of queries with a hit in the first K; chance exact for a random ranking; "
    "the interval a bootstrap over which objects are novel (docs/protocol.md).")


def _cell(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def per_object_rows(results: dict[str, Any]) -> dict[str, list[list[str]]]:
    """Per-object accuracies: Table 1 (by input) and Table 3 (embedded, by p), header first."""
    out = {}
    t1 = results.get("table1_per_object")
    if t1:
        kinds = list(t1)
        out["table1"] = [["object", *kinds]] + [
            [name, *(_cell(t1[k][name]) for k in kinds)] for name in t1[kinds[0]]]
    t3 = {p: row["per_object"]["embedded"] for p, row in results["table3"].items()
          if "per_object" in row}
    if t3:
        ps = list(t3)
        out["table3"] = [["object", *(f"p={p}" for p in ps)]] + [
            [name, *(_cell(t3[p][name]) for p in ps)] for name in t3[ps[0]]]
    return out


def _plain(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(rows: list[list[str]]) -> str:
    """Rows of strings (header first) as a Markdown table."""
    lines = ["| " + " | ".join(r) + " |" for r in rows]
    lines.insert(1, "|" + "|".join(" --- " for _ in rows[0]) + "|")
    return "\n".join(lines)


TITLES = {
    "table1": "Table 1: identification of train objects in novel poses (test accuracy)",
    "table2": "Table 2: accuracy against exploration length (one f2 per length)",
    "table3": "Table 3: identifying novel objects from an image (k-NN, k=3, 3 templates each)",
    "retrieval": "Retrieval over the whole novel gallery: image -> touch and touch -> image",
}


def methods_rows(methods: dict[str, dict[str, Any]], ps: tuple[str, ...] = ("2", "3", "5")
                 ) -> list[list[str]]:
    """The methods table: one row per method (and training set), the paper and chance."""
    header = ["method", "train set", "K", "novel pool", "T1 touch", "T1 image"]
    for p in ps:
        header += [f"p={p} raw", f"p={p} embedded"]
    rows = [header + ["time"]]
    for name, row in methods.items():
        t1, t3 = row.get("table1", {}), row.get("table3", {})
        line = [name, str(row.get("train_set") or "-"), str(row.get("n_train_objects", "-")),
                str(row.get("novel_pool") or "own"),
                f"{t1.get('ground_truth_haptics', float('nan')):.2f}",
                f"{t1.get('predicted_haptics', float('nan')):.2f}"]
        for p in ps:
            cell = t3.get(p, {})
            line += [_pm(cell["raw"]) if "raw" in cell else "-",
                     _pm(cell["embedded"]) if "embedded" in cell else "-"]
        seconds = row.get("seconds")
        rows.append(line + [f"{seconds / 60:.1f} min" if seconds is not None else "-"])
    paper = ["paper (published)", "11 ShapeNet", str(PAPER["n_train_objects"]), "14 ShapeNet",
             f"{PAPER['table1']['ground_truth_haptics']:.2f}",
             f"{PAPER['table1']['predicted_haptics']:.2f}"]
    chance = ["chance", "", "", "", "1/K", "1/K"]
    for p in ps:
        cell = PAPER["table3"].get(p, {})
        paper += [_pm(cell["raw"]) if cell else "-", _pm(cell["embedded"]) if cell else "-"]
        chance += [_pct(1 / int(p))] * 2
    return rows + [paper + ["-"], chance + [""]]


METHODS_NOTE = (
    "Novel pool: the store Table 3 drew its novel objects from (own: the training store's). "
    "T1: Table 1 (test poses of the train objects; for the embedding methods the nearest class "
    "centroid of training touch embeddings, from true touch and from the image). p=N: Table 3 "
    "on the novel objects, mean ± std over trials; raw: touch space (the paper's f1 output, or "
    "the embedding methods' raw head on standardised log-touch), embedded: the paper's f2 "
    "embedding, or the shared image-touch embedding.")


def format_tables(results: dict[str, Any]) -> str:
    """The tables of a run, beside the paper, as plain text for a terminal."""
    parts = []
    if "table1" in results:
        parts += [f"{TITLES[name]}\n{_plain(rows)}" for name, rows in _rows(results).items()]
    if "retrieval" in results:
        parts.append(f"{TITLES['retrieval']}\n{_plain(retrieval_rows(results['retrieval']))}")
    if len(results.get("methods", {})) > 1 or "table1" not in results:
        parts.append(f"Methods\n{_plain(methods_rows(results.get('methods', {})))}")
        retrieval = retrieval_methods_rows(results.get("methods", {}))
        if retrieval:
            parts.append(f"Methods: retrieval\n{_plain(retrieval)}")
    return "\n\n".join(parts)


# --------------------------------------------------------------------------- report.md


def _training_rows(results: dict[str, Any]) -> list[list[str]]:
    rows = [["network", "epochs run", "best epoch", "best val loss", "best val acc", "s/epoch"]]
    for name, s in results.get("training", {}).items():
        acc = s.get("best_val_acc")
        rows.append([name, str(s.get("epochs_run", "")), str(s.get("best_epoch", "")),
                     f"{s.get('best_val_loss', float('nan')):.4g}",
                     _pct(acc) if acc is not None else "-",
                     f"{s.get('seconds_per_epoch', float('nan')):.2f}"])
    return rows


def write_report(results: dict[str, Any], out_dir: str | os.PathLike,
                 histories: dict[str, dict] | None = None, *, embedding: Embedding | None = None,
                 examples: QueryExamples | None = None, figures: bool = True) -> Path:
    """Write out_dir/report.md and, unless ``figures`` is False, its PNG figures (those whose
    inputs are given); its path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    made = write_figures(results, out_dir, histories, embedding, examples) if figures else []

    ds, cfg = results.get("dataset", {}), results.get("config", {})
    protocol = cfg.get("protocol", {})
    tables = _rows(results)
    method = results.get("method", "?")
    about = results.get("description", {})
    pool = results.get("novel_pool", {})
    lines = [
        f"# darkdrawer: `{method}` {about.get('kind', 'method')}",
        "",
        about.get("summary", ""),
        "",
        f"Dataset: {ds.get('n_episodes', '?')} episodes of {ds.get('n_steps', '?')} steps, "
        f"{len(ds.get('train_objects', []))} train objects"
        + (f" (set `{ds['object_set']}`)" if ds.get("object_set") else "") + ", "
        f"{len(ds.get('novel_objects', []))} novel objects; splits "
        f"{ds.get('split_sizes', {})}; object set `{ds.get('object_set_hash', '')}`, "
        f"hand `{ds.get('hand_hash', '')}`.",
    ]
    if pool.get("separate_store"):
        lines.append(f"Novel pool of Table 3: `{pool.get('name') or pool.get('object_set_hash')}`"
                     f", {len(pool.get('objects', []))} objects "
                     f"({', '.join(pool.get('objects', []))}).")
    lines += [
        f"Profile: {'quick' if cfg.get('quick') else 'full'}; package "
        f"{cfg.get('package_version', '?')}; total time "
        f"{results.get('timing_seconds', {}).get('total', float('nan')):.0f} s.",
        "",
        f"## {TITLES['table1']}",
        "",
        markdown_table(tables["table1"]),
        "",
    ]
    if about.get("table1"):
        lines += [about["table1"], ""]
    if "table2" in tables:
        lines += [
            f"## {TITLES['table2']}",
            "",
            markdown_table(tables["table2"]),
            "",
            "Lengths beyond the episode are clipped to it (column 'steps used'); the f2 of the "
            "full length is the f2 of Table 1. The paper calls its 1-step result \"just over "
            "chance (0.04%)\"; chance with 11 objects is 1/11 = 9.1%.",
            "",
        ]
    space_note = about.get("table3", "")
    draws = next(iter(results["table3"].values())).get("interval", {}).get("draws", "?")
    lines += [
        f"## {TITLES['table3']}",
        "",
        markdown_table(tables["table3"]),
        "",
        f"Mean ± std (ddof 0) over {protocol.get('n_trials', '?')} trials of "
        f"{protocol.get('n_queries', '?')} queries; draw = `{protocol.get('draw', '?')}` "
        "(`query`: new objects and templates for every query, the paper's wording; `trial`: one "
        f"draw per trial). The interval over object sets resamples the target objects ({draws} "
        "draws; the distractors stay drawn from the whole pool). Touch query: true touch as the "
        "query instead of the image, on the same draws: what a perfect image side would reach. "
        f"{space_note}",
        "",
    ]
    retrieval = results.get("retrieval")
    if retrieval:
        gallery, boot = retrieval["gallery"], retrieval[DIRECTIONS[0]]["interval"]
        lines += [f"## {TITLES['retrieval']}", "", markdown_table(retrieval_rows(retrieval)), "",
                  f"{gallery['items']} episodes of {gallery['objects']} novel objects, "
                  f"{retrieval['space']} space, {retrieval['metric']} distance; intervals: "
                  f"{boot['draws']} draws of the objects (seed {boot['seed']}). "
                  + RETRIEVAL_NOTE, ""]
    per_object = per_object_rows(results)
    if per_object:
        lines += ["## Per object", ""]
        if "table1" in per_object:
            lines += ["Table 1, test accuracy of each train object by input:", "",
                      markdown_table(per_object["table1"]), ""]
        if "table3" in per_object:
            lines += ["Table 3, embedded space: accuracy of the queries of each novel object:",
                      "", markdown_table(per_object["table3"]), ""]
    chosen = results.get("selection")
    if chosen:
        pool = chosen["validation_pool"]
        rows = [["settings", *(f"p={p}" for p in chosen["candidates"][0]["table3"]), "score"]]
        rows += [[", ".join(f"{k}={v}" for k, v in c["settings"].items()) or "(none)",
                  *(_pct(a) for a in c["table3"].values()), _pct(c["score"])]
                 for c in chosen["candidates"]]
        lines += ["## Settings chosen on validation objects", "",
                  f"Each candidate trained as above and scored by Table 3 ({chosen['space']}, "
                  f"mean over p) on the {len(pool['objects'])} validation objects of "
                  f"`{pool.get('name') or pool.get('object_set_hash')}`, never on the test "
                  f"objects; chosen: {chosen['chosen'] or '(nothing to choose)'}.", "",
                  markdown_table(rows), ""]
    if results.get("methods"):
        lines += ["## Methods", "", markdown_table(methods_rows(results["methods"])), "",
                  METHODS_NOTE, ""]
    lines += [
        "## Training",
        "",
        markdown_table(_training_rows(results)),
        "",
        "## Figures",
        "",
    ]
    captions = {**FIGURES, **dict(about.get("figures", ()))}
    lines += [f"![{captions[name]}]({name})\n\n{captions[name]}.\n" for name in made]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
