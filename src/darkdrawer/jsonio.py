"""JSON files that people read: indented, with lists of numbers kept on one line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def dumps_json(value: Any, indent: int = 2, _level: int = 0) -> str:
    """JSON text, indented, with lists of numbers or strings kept on one line."""
    value = _plain_json(value)
    pad, inner = " " * indent * _level, " " * indent * (_level + 1)
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(str(k))}: {dumps_json(v, indent, _level + 1)}"
                 for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        items = [inner + dumps_json(v, indent, _level + 1) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(value, allow_nan=False, default=_json_default)


def _plain_json(value: Any) -> Any:
    if isinstance(value, (np.ndarray, np.generic, tuple, set, frozenset, Path)):
        return _json_default(value)
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to config.json")
