"""The one registry of methods, and the loader that turns a checkpoint into a trained model.

``METHODS`` holds the built-in methods and, after them, every installed plug-in's: a package
that declares an entry point in the group ``darkdrawer.methods`` whose object is a ``Method``
(examples/plugin in the repository is one). Every command, the report, the drawer and the
contract test (tests/test_method_contract.py) then serve it, with no change to darkdrawer.
Plug-ins are looked up once, on the first use of ``METHODS``. One whose module fails to import
is skipped with a warning naming it; one whose object is not a Method, or whose name is taken,
is refused (PluginError), since serving it either way would run something other than asked.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterator, Mapping
from importlib.metadata import EntryPoint, entry_points

from darkdrawer import shipped
from darkdrawer.methods import embedding, paper
from darkdrawer.methods.base import Method, Model
from darkdrawer.methods.checkpoint import (
    CheckpointError,
    checkpoint_digest,
    checkpoint_dir,
    load_weights,
    read_config,
)
from darkdrawer.sim import hand

ENTRY_POINT_GROUP = "darkdrawer.methods"
BUILT_IN: tuple[Method, ...] = (paper.METHOD, *embedding.METHODS)
DEFAULT_METHOD = paper.METHOD.name  # the paper's method, the baseline
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")  # what --method NAME,NAME can name


class PluginError(RuntimeError):
    """An installed plug-in's entry point does not give a usable, uniquely named Method."""


class PluginWarning(UserWarning):
    """An installed plug-in's entry point failed to import; its method is not served."""


def _origin(point: EntryPoint) -> str:
    """Where an entry point comes from, for messages: distribution, name and target."""
    dist = point.dist.name if point.dist is not None else "an unnamed distribution"
    return f"entry point {point.name!r} = {point.value!r} of distribution {dist!r}"


def discover(built_in: tuple[Method, ...] = BUILT_IN) -> dict[str, Method]:
    """The built-in methods, then each installed plug-in's (by distribution, entry point): name
    -> Method. PluginWarning skips a plug-in that fails to import; PluginError refuses one that
    is not a Method, has a name --method cannot take, or reuses a name."""
    methods = {m.name: m for m in built_in}
    origins = dict.fromkeys(methods, "darkdrawer's built-in methods")
    points = sorted(entry_points(group=ENTRY_POINT_GROUP),
                    key=lambda p: (p.dist.name if p.dist is not None else "", p.name))
    for point in points:
        origin = _origin(point)
        try:
            method = point.load()
        except Exception as err:  # whatever the plug-in's own import raises
            warnings.warn(f"plug-in method skipped: {origin} failed to import: "
                          f"{type(err).__name__}: {err}", PluginWarning, stacklevel=2)
            continue
        if not isinstance(method, Method):
            hint = (" (a class: point the entry point at an instance)"
                    if isinstance(method, type) and issubclass(method, Method) else "")
            raise PluginError(f"{origin} gives {type(method).__name__} {method!r}, not a "
                              f"darkdrawer Method{hint}")
        name = getattr(method, "name", None)
        if not isinstance(name, str) or not NAME.fullmatch(name) or name == "all":
            raise PluginError(f"{origin}: its method's name {name!r} is not a name --method "
                              f"can take (letters, digits, _.+-; not 'all')")
        if name in methods:
            raise PluginError(f"{origin}: method name {name!r} is already taken by "
                              f"{origins[name]}")
        methods[name], origins[name] = method, origin
    return methods


class _Registry(Mapping[str, Method]):
    """Name -> Method: the built-ins and the installed plug-ins, discovered on first use."""

    def __init__(self) -> None:
        self._methods: dict[str, Method] | None = None
        self._discovering = False

    def _loaded(self) -> dict[str, Method]:
        if self._methods is None:
            if self._discovering:
                raise PluginError("a plug-in's import used the method registry while the "
                                  "plug-ins were being discovered")
            self._discovering = True
            try:
                self._methods = discover()
            finally:
                self._discovering = False
        return self._methods

    def __getitem__(self, name: str) -> Method:
        return self._loaded()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._loaded())

    def __len__(self) -> int:
        return len(self._loaded())

    def __repr__(self) -> str:
        return f"METHODS({', '.join(self)})"


METHODS: Mapping[str, Method] = _Registry()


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
               sensor_names: list[str] | None = None, verify: bool = True) -> Model:
    """A trained model from a checkpoint directory, the run folder holding one, or the name of
    a shipped model (darkdrawer.shipped; eval mode).

    Refuses (CheckpointError) a checkpoint of another method than ``method``, of other touch
    sensors or another hand layout (by default this package's), or of another object set than
    ``object_set_hash`` when given; one whose files differ from their digests unless ``verify``
    is False.
    """
    directory = checkpoint_dir(shipped.resolve(path))
    name = os.fspath(path) if directory.parent == shipped.MODELS_DIR else None
    config = read_config(
        directory, expect_method=method, expect_object_set_hash=object_set_hash,
        expect_sensor_names=list(sensor_names or hand.TOUCH_SENSORS),
        expect_hand_hash=hand_hash or hand.hand_hash(), verify=verify)
    try:
        found = get_method(config.get("method"))
    except KeyError as err:
        raise CheckpointError(f"checkpoint {directory}: {err.args[0]}") from None
    model = found.build(config, directory)
    load_weights(directory, config, model.f1, model.f2)
    model.checkpoint = {**config, "directory": str(directory), "shipped": name,
                        "digest": checkpoint_digest(directory)}
    return model

