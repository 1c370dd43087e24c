"""The commands' work: ``reproduce`` (dataset, training, tables, report), ``train``, ``evaluate``.

Every method is reached through the registry (darkdrawer.methods.registry): one code path for
the paper's method and every other.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from darkdrawer import artefacts
from darkdrawer.dataset import location
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import EpisodeData, StoreError, load_episodes, open_store
from darkdrawer.evaluation.compare import write_summary
from darkdrawer.evaluation.run import run_method, tables
from darkdrawer.evaluation.select import with_grid
from darkdrawer.methods.checkpoint import CHECKPOINT_KIND, config_from_dict, save_checkpoint
from darkdrawer.methods.protocol import (
    ProtocolConfig,
    RunSettings,
    check_pool,
    check_unseen_pool,
    checkpoint_splits,
    pool_summary,
    protocol_splits,
    split_record,
)
from darkdrawer.methods.registry import (
    DEFAULT_METHOD,
    get_method,
    load_model,
    parse_methods,
)
from darkdrawer.methods.training import checkpoint_meta, torch_settings
from darkdrawer.options import LOCAL, RunOptions

FULL_EPISODES = 500  # per object: the paper's dataset
QUICK_EPISODES = 40  # per object: the quick profile


def dataset_config(object_set: str = "default", quick: bool = False, seed: int = 0,
                   decompose: str = "auto") -> GenerateConfig:
    """The dataset the protocol uses: the paper's (500 episodes per object) or the quick one."""
    return GenerateConfig(object_set=object_set, seed=seed, decompose=decompose,
                          episodes_per_object=QUICK_EPISODES if quick else FULL_EPISODES)


def default_store(object_set: str, quick: bool) -> Path:
    """Where ``reproduce`` keeps its dataset: data/<set>[-quick].zarr."""
    name = object_set.replace(":", "_").replace("/", "_")
    return Path("data") / f"{name}{'-quick' if quick else ''}.zarr"


def ensure_dataset(cfg: GenerateConfig, store, options: RunOptions = LOCAL,
                   progress: bool = True) -> EpisodeData:
    """Load the store (a path or URL), generating (or resuming) it first as ``options`` say
    when it is missing or unfinished; its chunk checksums verified unless ``options.verify``
    is False."""
    try:
        open_store(store)
    except StoreError:
        generate(cfg, store, options, show_progress=progress)
    return load_episodes(store, options.verify)


def store_object_set(store) -> str | None:
    """The object set name a store was generated from (its attributes)."""
    return open_store(store).attrs.get("object_set", {}).get("name")


def novel_pool(novel_set: str | None = None, novel_data=None, quick: bool = False,
               seed: int = 0, progress: bool = True, decompose: str = "auto",
               options: RunOptions = LOCAL) -> tuple[EpisodeData | None, str | None]:
    """Table 3's novel pool from another store (``novel_data``), or from an object set such as
    "folder:PATH" whose store is generated when missing (data/<set>.zarr, every object of a
    folder being novel); (None, None) when neither is given: the training store's own."""
    if novel_data is not None:
        return load_episodes(novel_data, options.verify), store_object_set(novel_data)
    if novel_set is None:
        return None, None
    store = default_store(novel_set, quick)
    return ensure_dataset(dataset_config(novel_set, quick, seed, decompose), store, options,
                          progress), novel_set


def _is_run(path: Path) -> bool:
    """A run folder of ``reproduce``: its checkpoint and results, or the runs of several methods
    with their comparison."""
    if CHECKPOINT_KIND.recognise(path / "checkpoint") or isinstance(
            artefacts.read_json(path / "results.json"), dict):
        return True
    runs = [p for p in path.iterdir() if p.is_dir()]
    return bool(runs) and all(_is_run(p) for p in runs)


RUN_KIND = artefacts.Kind("darkdrawer run folder", True, _is_run)


def _same_run(names: list[str], quick: bool, seed: int):
    """Whether a run folder holds the runs of exactly these methods, profile and seed (then a
    rerun replaces it): its results.json, or one folder per method with theirs."""
    def same(path: Path) -> bool:
        where = [path] if len(names) == 1 else [path / name for name in names]
        found = [artefacts.read_json(p / "results.json") or {} for p in where]
        return all(r.get("config", {}).get("method") == name
                   and r["config"].get("quick") == quick
                   and r["config"].get("protocol", {}).get("seed") == seed
                   for r, name in zip(found, names, strict=True))
    return same


def _same_checkpoint(method: str, object_set_hash: str, seed: int):
    """Whether a checkpoint is this method's, trained on this object set with this seed."""
    def same(path: Path) -> bool:
        config = artefacts.read_json(path / "config.json") or {}
        return (config.get("method"), config.get("object_set_hash"),
                config.get("protocol", {}).get("seed")) == (method, object_set_hash, seed)
    return same


def run_settings(seed: int, quick: bool, options: RunOptions) -> RunSettings:
    """What a method's training takes: ``seed``, the ``quick`` profile, ``options``' threads and
    device."""
    return RunSettings(seed=seed, threads=options.threads, quick=quick, device=options.device)


def reproduce(out: Path, object_set: str | None = None, method: str = DEFAULT_METHOD,
              data_path=None, seed: int = 0, quick: bool = False, progress: bool = True,
              novel_set: str | None = None, novel_data=None, select_on=None,
              decompose: str = "auto", grid: list[str] | None = None,
              options: RunOptions = LOCAL, overwrite: bool = False,
              figures: bool = True) -> dict[str, Any]:
    """Generate the dataset when missing, train ``method`` (a name, "a,b,c" or "all"), run its
    tables, write the report. Several methods: each in out/<name>/, the comparison in out/.
    ``select_on``: a store of validation objects on which each method's settings are chosen
    first (evaluation.select); Table 3 then runs once with the chosen ones. ``decompose``: how
    the meshes of a folder set to generate become convex parts. Stores are paths or URLs,
    generated as ``options`` say when missing (and verified unless ``options.verify`` is
    False); ``seed`` seeds the dataset, the splits and the training, ``quick`` picks the small
    profile. ``grid``: axes ("name=v1,v2") searched with ``select_on`` in place of (or beside)
    each method's declared ones. ``out`` is checked before any work (artefacts.claim): a run
    of other methods, profile or seed there is replaced only with ``overwrite``. ``figures``
    False: the report without its PNG figures (drawing them takes 2-4 s a method).

    ``object_set`` (default "default") is what a missing store is generated from; a missing
    ``data_path`` is refused unless ``object_set`` is given (a mistyped path is not a wish to
    generate the default set there).
    """
    options.validate()
    settings = run_settings(seed, quick, options)
    methods = parse_methods(method)
    if grid:
        if select_on is None:
            raise ValueError("a grid is searched on a validation pool: give --select-on STORE")
        methods = [with_grid(m, grid) for m in methods]
    artefacts.claim(out, RUN_KIND, overwrite,
                    same=_same_run([m.name for m in methods], settings.quick, settings.seed))
    if data_path is not None and object_set is None and not location.exists(data_path):
        raise FileNotFoundError(f"no dataset store at {data_path}; give --set NAME to generate "
                                "one there, or check the path")
    object_set = object_set or "default"
    store = data_path if data_path else default_store(object_set, settings.quick)
    data = ensure_dataset(dataset_config(object_set, settings.quick, settings.seed, decompose),
                          store, options, progress)
    pool, pool_name = novel_pool(novel_set, novel_data, settings.quick, settings.seed, progress,
                                 decompose, options)
    train_set = store_object_set(store)
    run = {"protocol": ProtocolConfig(seed=settings.seed), "novel": pool,
           "train_set": train_set, "novel_set": pool_name or train_set, "progress": progress,
           "figures": figures}
    if select_on is not None:
        run.update(select_on=load_episodes(select_on, options.verify),
                   select_set=store_object_set(select_on))
    if len(methods) == 1:
        return run_method(methods[0], data, out, settings, **run)
    runs = {m.name: run_method(m, data, Path(out) / m.name, settings, **run) for m in methods}
    return write_summary(runs, Path(out))


def train(store, out: Path, method: str = DEFAULT_METHOD, seed: int = 0, quick: bool = False,
          progress: bool = True, options: RunOptions = LOCAL, overwrite: bool = False) -> Path:
    """Train ``method`` on a store's (path or URL) train objects under the protocol (``seed``,
    the ``quick`` profile, ``options``' threads and device); the checkpoint ``out``, checked
    before the work: a checkpoint of another method, object set or seed there is replaced only
    with ``overwrite``."""
    options.validate()
    settings = run_settings(seed, quick, options)
    found = get_method(method)
    trained_on = open_store(store).attrs["object_set"]["content_hash"]
    artefacts.claim(out, CHECKPOINT_KIND, overwrite,
                    same=_same_checkpoint(found.name, trained_on, settings.seed))
    data = load_episodes(store, options.verify)
    protocol = ProtocolConfig(seed=settings.seed)
    splits = protocol_splits(data, protocol, found.description.label_free)
    with torch_settings(settings.threads, settings.device):
        model, _ = found.train(data, splits, settings, progress)
    return save_checkpoint(out, found.name, model.f1, model.f2,
                           checkpoint_meta(data, split_record(data, splits),
                                           protocol=asdict(protocol), **model.config))


def evaluate(store, checkpoint: Path, quick: bool = False, progress: bool = True, *,
             method: str | None = None, novel_set: str | None = None,
             novel_data=None, seed: int = 0, options: RunOptions = LOCAL) -> dict[str, Any]:
    """Tables 1 and 3 of a checkpoint (or run folder) under the protocol it was trained with:
    Table 1 on the store's test poses, Table 3 on its novel objects or the novel pool's.

    The store must hold the checkpoint's object set; ``method``, when given, must be its method.
    A novel pool holding an object or episode the checkpoint trained on is refused
    (LeakageError).
    ``seed`` seeds a ``novel_set`` store generated when missing; the networks run on
    ``options.device`` with ``options.threads`` torch threads.
    """
    options.validate()
    data = load_episodes(store, options.verify)
    model = load_model(checkpoint, method=method, object_set_hash=data.object_set_hash,
                       hand_hash=data.hand_hash, sensor_names=list(data.sensor_names),
                       verify=options.verify).to(options.device)
    saved = model.checkpoint.get("protocol")
    protocol = config_from_dict(ProtocolConfig, saved) if saved else ProtocolConfig()
    protocol = protocol.quick() if quick else protocol
    pool, pool_name = novel_pool(novel_set, novel_data, quick, seed, progress, options=options)
    pool = check_pool(data, pool)
    splits = checkpoint_splits(model.checkpoint, data, protocol,
                               model.method.description.label_free)
    check_unseen_pool(model.checkpoint, pool, protocol.n_templates, "Table 3's novel pool")
    with torch_settings(options.threads):
        results = tables(model, data, splits, pool, protocol, progress)
    return {"method": model.method.name, **results,
            "checkpoint": model.checkpoint["directory"],
            "identifier": model.record(),
            "novel_pool": pool_summary(pool, protocol.n_templates,
                                       pool_name or store_object_set(store),
                                       pool is not data),
            "config": {"protocol": asdict(protocol)}}
