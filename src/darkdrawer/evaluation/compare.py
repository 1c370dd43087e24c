"""Methods compared: one results.json and report.md over several runs, beside the paper."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from darkdrawer.evaluation.published import PAPER
from darkdrawer.evaluation.report import (
    METHODS_NOTE,
    RETRIEVAL_NOTE,
    markdown_table,
    methods_rows,
    retrieval_methods_rows,
)
from darkdrawer.jsonio import dumps_json


def write_summary(runs: dict[str, dict[str, Any]], out_dir: str | os.PathLike) -> dict[str, Any]:
    """Compare runs (label -> results of one run, each in out_dir/<label>/ or elsewhere):
    out_dir/results.json with "methods" (one row per run) and out_dir/report.md; the summary."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: dict[str, Any] = {}
    for label, results in runs.items():
        for name, row in results.get("methods", {}).items():
            rows[label if len(results["methods"]) == 1 else f"{label}/{name}"] = {
                "method": name, **row}
    first = next(iter(runs.values()), {})
    summary = {
        "methods": rows,
        "runs": {label: os.path.relpath(_run_dir(r, label), out_dir) for label, r in runs.items()},
        "novel_pool": first.get("novel_pool"),
        "config": {"protocol": first.get("config", {}).get("protocol"),
                   "quick": first.get("config", {}).get("quick"),
                   "package_version": first.get("config", {}).get("package_version")},
        "paper": {"table1": PAPER["table1"], "table3": PAPER["table3"],
                  "n_train_objects": PAPER["n_train_objects"]},
    }
    text = dumps_json(summary)
    (out_dir / "results.json").write_text(text + "\n")
    protocol = summary["config"]["protocol"] or {}
    pool = summary["novel_pool"] or {}
    retrieval = retrieval_methods_rows(rows)
    lines = [
        "# darkdrawer: methods compared",
        "",
        f"Table 3 on {len(pool.get('objects', []))} novel objects "
        f"({', '.join(pool.get('objects', []))})"
        + (f" from `{pool['name']}`" if pool.get("name") else "") + "; "
        f"{protocol.get('n_trials', '?')} trials of {protocol.get('n_queries', '?')} queries, "
        f"k={protocol.get('k', '?')}, {protocol.get('n_templates', '?')} templates per object, "
        f"draw = `{protocol.get('draw', '?')}`.",
        "",
        markdown_table(methods_rows(rows)),
        "",
        METHODS_NOTE,
        "",
        *([markdown_table(retrieval), "", RETRIEVAL_NOTE, ""] if retrieval else []),
        "Each run's own report: " + ", ".join(
            f"[{label}]({Path(rel) / 'report.md'})" for label, rel in summary["runs"].items())
        + ".",
    ]
    (out_dir / "report.md").write_text("\n".join(lines) + "\n")
    return json.loads(text)


def collect_runs(run_dirs: list[str | os.PathLike]) -> dict[str, dict[str, Any]]:
    """Results of finished runs by label "<method> @ <train set>" (for write_summary)."""
    runs = {}
    for d in run_dirs:
        results = json.loads((Path(d) / "results.json").read_text())
        for name, row in results.get("methods", {}).items():
            label = f"{name} @ {row.get('train_set') or Path(d).name}"
            runs[label] = {**results, "methods": {name: row}, "run_dir": str(d)}
    return runs


def _run_dir(results: dict[str, Any], label: str) -> Path:
    if "run_dir" in results:
        return Path(results["run_dir"])
    return Path(results["checkpoint"]).parent if "checkpoint" in results else Path(label)
