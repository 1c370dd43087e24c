"""Exploration policies measured by what matters: identification of objects never trained on.

For each policy (the routine, random primitives, a learned run) and each step budget: the
training shapes are explored by that policy at that budget, a set encoder (evidence.fit) learns
to classify them, and the evaluation objects are explored ``eval_episodes`` times each. In each
of ``drawers`` draws of p candidates, the target's touch from one exploration (the query) is
matched to each candidate's touch from another (its template) by nearest embedding: Table 3's
touch-query ceiling, per policy and budget, on the same draws for every row, with Wilson
intervals. With ``image_query``, Table 3's image query too: the query is the target's image in
that episode's pose, embedded by an image encoder trained on the training shapes' images onto
their explorations' embeddings (image.py), on the same draws. Explorations and images are kept
in ``out/explorations/`` and reused when asked for again.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from darkdrawer.artefacts import Kind, claim
from darkdrawer.exploration import evidence, image, rollouts
from darkdrawer.stats import wilson

RESULTS = Kind("learned-exploration evaluation", True, lambda p: (p / "results.json").is_file()
               or (p / "explorations").is_dir())
POOLS = {"validation": ("procedural-val:40", "novel"), "test": ("default", "novel")}  # (set, split)


@dataclass(frozen=True)
class ExploreEvalConfig:
    """What ``evaluate`` measures: the scene, the pools, the budgets and the draws."""

    scene: str = "free"
    train_set: str = "procedural:300"  # its "train" split: what each policy's encoder learns
    eval_set: str = POOLS["validation"][0]  # where choices are made; POOLS["test"]: run once
    eval_split: str = POOLS["validation"][1]
    budgets: tuple[int, ...] = (150, 500)  # control steps an exploration
    train_episodes: int = 4
    eval_episodes: int = 3
    drawers: int = 200
    ps: tuple[int, ...] = (2, 3, 5)
    seed: int = 0
    evidence: evidence.EvidenceConfig = field(default_factory=evidence.EvidenceConfig)
    image_query: bool = True  # Table 3's image query beside the touch query
    image: image.ImageQueryConfig = field(default_factory=image.ImageQueryConfig)

    def __post_init__(self):
        if self.eval_episodes < 2:
            raise ValueError("eval_episodes must be >= 2: a template and a query")
        if not self.budgets or min(self.budgets) < 1 or min(self.ps) < 2:
            raise ValueError(f"budgets must be >= 1 step and p >= 2, got {self.budgets}, "
                             f"{self.ps}")


QUICK = ExploreEvalConfig(train_set="procedural:8", eval_set="procedural-val:6",
                          budgets=(75,), train_episodes=2,
                          eval_episodes=2, drawers=20, ps=(2,),
                          evidence=evidence.EvidenceConfig(epochs=3),
                          image=image.ImageQueryConfig(epochs=2))


def nearest_template(queries: np.ndarray, templates: np.ndarray, labels: np.ndarray,
                     episodes: int, p: int, drawers: int, seed: int) -> np.ndarray:
    """Per draw, whether the target's query (a later episode's row of ``queries``) is nearest
    its own template (episode 0's row of ``templates``) among p candidates': (drawers,) bool.
    Rows of both (E, D) are ``episodes`` per object in label order; the touch query passes the
    touch embeddings as both, the image query the images' as ``queries``. The draws depend on
    ``seed`` and the pool's shape alone."""
    n = int(labels.max()) + 1
    if p > n:
        raise ValueError(f"p = {p} needs at least {p} objects, the pool has {n}")
    rng = np.random.default_rng(seed)
    out = np.empty(drawers, bool)
    for d in range(drawers):
        candidates = rng.choice(n, p, replace=False)  # candidates[0] is the target
        query = queries[candidates[0] * episodes + rng.integers(1, episodes)]
        out[d] = np.argmin(np.linalg.norm(templates[candidates * episodes] - query,
                                          axis=1)) == 0
    return out


def _kept(out: Path, key: str) -> Path:
    """Where ``key``'s arrays are kept in ``out/explorations``."""
    return out / "explorations" / (key.replace(":", "_").replace("/", "_") + ".npz")


def _explorations(out: Path, scene: str, object_set: str, split: str,
                  spec: rollouts.PolicySpec, budget: int, episodes: int, seed: int,
                  workers, show_progress) -> rollouts.Explorations:
    """``rollouts.explore``, kept in ``out/explorations`` and read back when asked again."""
    path = _kept(out, f"{spec.name()}-{scene}-{object_set}-{split}-{budget}-{episodes}-{seed}")
    if path.is_file():
        return rollouts.Explorations.load(path)
    data = rollouts.explore(scene, object_set, split, spec, budget, episodes, seed, workers,
                            show_progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    data.save(path)
    return data


def _images(out: Path, scene: str, object_set: str, split: str, episodes: int, seed: int,
            workers, show_progress) -> np.ndarray:
    """``rollouts.images``, kept in ``out/explorations`` beside the explorations."""
    path = _kept(out, f"images-{scene}-{object_set}-{split}-{episodes}-{seed}")
    if path.is_file():
        with np.load(path) as z:
            return z["images"]
    images = rollouts.images(scene, object_set, split, episodes, seed, workers, show_progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, images=images)
    return images


def evaluate(out: str | Path, policies: list[rollouts.PolicySpec],
             cfg: ExploreEvalConfig = ExploreEvalConfig(), workers: int | None = None,
             show_progress: bool = True) -> dict:
    """Touch-query (and image-query) identification of each policy at each budget (see the
    module): the results (written to ``out/results.json``, ``table.md`` and
    ``identification.png``)."""
    out = claim(out, RESULTS)
    for spec in policies:
        if spec.run is not None:
            trained = json.loads((Path(spec.run) / "config.json").read_text())["scene"]
            if trained != cfg.scene:
                raise ValueError(f"{spec.run}: trained in the {trained} scene, evaluated in "
                                 f"the {cfg.scene} one")
    eval_set, eval_split = cfg.eval_set, cfg.eval_split
    rows = []
    if cfg.image_query:  # the same poses for every policy and budget
        train_images = _images(out, cfg.scene, cfg.train_set, "train", cfg.train_episodes,
                               cfg.seed, workers, show_progress)
        pool_images = _images(out, cfg.scene, eval_set, eval_split, cfg.eval_episodes,
                              cfg.seed + 1, workers, show_progress)
    for spec in policies:
        for budget in cfg.budgets:
            train = _explorations(out, cfg.scene, cfg.train_set, "train", spec, budget,
                                  cfg.train_episodes, cfg.seed, workers, show_progress)
            net = evidence.fit(train.tokens, train.lengths, train.labels, len(train.names),
                               cfg.evidence)
            pool = _explorations(out, cfg.scene, eval_set, eval_split, spec, budget,
                                 cfg.eval_episodes, cfg.seed + 1, workers, show_progress)
            emb = evidence.embed(net, pool.tokens, pool.lengths)
            queries = {"": emb}
            if cfg.image_query:
                encoder = image.fit(train_images,
                                    evidence.embed(net, train.tokens, train.lengths), cfg.image)
                queries["image:"] = image.embed(encoder, pool_images)
            row = {"policy": spec.name(), "budget": budget,
                   "primitives": float(pool.lengths.mean())}
            for prefix, query in queries.items():
                for p in cfg.ps:
                    hits = nearest_template(query, emb, pool.labels, cfg.eval_episodes, p,
                                            cfg.drawers, cfg.seed)
                    row[f"{prefix}p{p}"] = {"rate": float(hits.mean()),
                                            "interval": list(wilson(int(hits.sum()), len(hits)))}
            rows.append(row)
    results = {"config": asdict(cfg), "objects": [eval_set, eval_split], "rows": rows}
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "table.md").write_text(table(results))
    plot(results, out / "identification.png")
    return results


def table(results: dict) -> str:
    """The results as a markdown table: one row per policy and budget, the touch query's
    columns, then the image query's where measured."""
    ps = results["config"]["ps"]
    keys = [f"p{p}" for p in ps]
    heads = [f"touch query, p = {p}" for p in ps]
    if results["rows"] and f"image:p{ps[0]}" in results["rows"][0]:
        keys += [f"image:p{p}" for p in ps]
        heads += [f"image query, p = {p}" for p in ps]
    lines = ["| policy | steps | primitives | " + " | ".join(heads) + " |",
             "|" + "---|" * (3 + len(keys))]
    for r in results["rows"]:
        cells = [f"{r[k]['rate']:.3f} [{r[k]['interval'][0]:.2f}, {r[k]['interval'][1]:.2f}]"
                 for k in keys]
        lines.append(f"| {r['policy']} | {r['budget']} | {r['primitives']:.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(results: dict, path: Path) -> None:
    """Identification at the middle p against steps, one line per policy, with intervals (the
    image query dashed, where measured)."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    ps = results["config"]["ps"]
    p = ps[len(ps) // 2]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for name in dict.fromkeys(r["policy"] for r in results["rows"]):
        rows = sorted((r for r in results["rows"] if r["policy"] == name),
                      key=lambda r: r["budget"])
        x = [r["budget"] for r in rows]
        colour = None
        for key, style, label in ((f"p{p}", "-", name), (f"image:p{p}", "--", f"{name}, image")):
            if key not in rows[0]:
                continue
            lo, hi = zip(*(r[key]["interval"] for r in rows), strict=True)
            (line,) = ax.plot(x, [r[key]["rate"] for r in rows], style, marker="o", label=label,
                              color=colour)
            colour = line.get_color()
            ax.fill_between(x, lo, hi, alpha=0.15, color=colour)
    ax.set(xlabel="control steps an exploration", ylabel=f"identification (p = {p})",
           ylim=(0, 1.02), title=f"{results['config']['scene']} scene, "
                                 f"{results['objects'][0]}")
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
