"""The shipped models: listed with their figures, loaded by name wherever a checkpoint is taken,
the drawer's default in their mode, and tested as models (their recorded figure on a small
store, within the band another processor's rounding may move it)."""

import json
import re
from pathlib import Path

import pytest

import darkdrawer
from darkdrawer import shipped
from darkdrawer.cli import main
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import load_episodes
from darkdrawer.drawer.mode import MODES
from darkdrawer.evaluation.retrieval import novel_map
from darkdrawer.options import RunOptions

NAMES = list(shipped.cards())
README = Path(__file__).parent.parent / "README.md"


def test_models_lists_every_shipped_model_with_its_figures_and_size(capsys):
    assert main(["models", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == NAMES and NAMES
    for row in rows:
        folder = shipped.path(row["name"])
        assert row["size_bytes"] == sum(p.stat().st_size for p in folder.iterdir())
        assert set(row["figures"]["table3"]) == {"2", "3", "5"}
        lo, hi = row["figures"]["drawer"]["interval"]
        assert lo <= row["figures"]["drawer"]["overall_success"] <= hi
        assert row["trained_with"].startswith("darkdrawer train")
    assert {shipped.best(mode) is not None for mode in MODES} == {True}
    assert main(["models"]) == 0 and "(default)" in capsys.readouterr().out


def _key(store: dict) -> str:
    return json.dumps(store, sort_keys=True)


@pytest.fixture(scope="module")
def check_stores(tmp_path_factory):
    """The small stores the shipped models' cards record their check figure on, each once."""
    folder = tmp_path_factory.mktemp("c")
    stores = {_key(c["figures"]["check"]["store"]): c["figures"]["check"]["store"]
              for c in shipped.cards().values()}
    return {key: load_episodes(generate(GenerateConfig(**cfg), folder / f"{k}.zarr",
                                        RunOptions(workers=2), show_progress=False))
            for k, (key, cfg) in enumerate(stores.items())}


@pytest.mark.parametrize("name", NAMES)
def test_a_shipped_model_loads_by_name_as_its_methods_networks(name):
    """By name, verified (its digests), as its method's networks: a change of architecture
    fails to load it; its check store is its mode's and aim's."""
    card = shipped.cards()[name]
    model = darkdrawer.load_model(name)
    assert model.checkpoint["shipped"] == name and model.method.name == card["method"]
    assert model.record()["shipped"] == name
    aim = model.checkpoint.get("aim", "centre")  # older checkpoints: the centre's, unrecorded
    assert card["figures"]["check"]["store"] == shipped.check_store(card["mode"], aim)


@pytest.mark.heavy  # two stores generated and four models run on them: make test loads each
@pytest.mark.rounding
@pytest.mark.parametrize("name", NAMES)
def test_a_shipped_model_gives_its_recorded_figure(name, check_stores):
    """On the check store of its mode, its recorded figure within the card's band, the same
    twice. Measured natively and under capped kernels on 2 episodes an object: joint-sequence
    0.86677 both, joint-sequence-free-felt 0.65595 both, paper (float16) 0.36263 both,
    paper-free-felt (float16) 0.27826 and 0.27809; the band, 0.02, is 30 times the largest move
    seen on any check store (0.0006, on 4 episodes an object)."""
    check = shipped.cards()[name]["figures"]["check"]
    model = darkdrawer.load_model(name)
    store = check_stores[_key(check["store"])]
    figure = novel_map(model, store)
    assert abs(figure - check["value"]) <= check["band"], (figure, check)
    assert novel_map(model, store) == figure


def test_the_drawer_defaults_to_the_best_shipped_model_of_its_mode():
    """retrieve's identifier with no --checkpoint (the one its trials and --json name, as
    test_artefacts.py checks for a checkpoint), by name, and the baseline by its name."""
    from darkdrawer.cli import build_parser
    from darkdrawer.cli.drawer import _drawer_setup

    def identifier(*argv):
        args = build_parser(only=["retrieve"]).parse_args(["retrieve", "--workers", "1", *argv])
        return _drawer_setup(args, "retrieve")[2]

    for mode in MODES:
        assert identifier("--mode", mode).record()["shipped"] == shipped.best(mode)
    assert identifier("--checkpoint", "joint-sequence").record()["shipped"] == "joint-sequence"
    assert identifier("--checkpoint", shipped.BASELINE) is None  # the baseline, made by retrieve
    with pytest.raises(KeyError, match="no shipped model 'nosuch'"):
        shipped.path("nosuch")


def test_the_drawers_policy_is_its_modes_for_its_model_with_the_flags_over_it():
    """The policy a drawer command resolves once: the free mode's chosen one, aimed as the best
    free model's store was (felt), the flags over it; the clamped mode refuses the touch
    grasp by name."""
    from darkdrawer.cli import build_parser
    from darkdrawer.cli.drawer import _drawer_setup

    def policy(*argv):
        args = build_parser(only=["retrieve"]).parse_args(["retrieve", "--workers", "1", *argv])
        return _drawer_setup(args, "retrieve")[4]

    free = policy("--mode", "free")
    assert (free.aim, free.explorations, free.margin, free.touch_grasp) == ("felt", 5, 0.2,
                                                                            False)
    again = policy("--mode", "free", "--explorations", "2", "--margin", "inf", "--touch-grasp")
    assert (again.explorations, again.margin, again.touch_grasp) == (2, float("inf"), True)
    assert again.to_json()["margin"] is None  # JSON has no inf
    clamped = policy("--mode", "clamped")
    assert (clamped.aim, clamped.explorations) == ("centre", 1)
    with pytest.raises(ValueError, match="touch_grasp is the free mode's"):
        policy("--mode", "clamped", "--touch-grasp")


def test_the_readmes_python_runs_the_drawer(capsys):
    """The README's lines of Python, as they are: a shipped model, the env, one drawer."""
    text = README.read_text()
    block = re.search(r"## Run the drawer from Python\n.*?```python\n(.*?)```", text, re.S)
    exec(compile(block.group(1), "README.md", "exec"), {})  # noqa: S102 - the README's own code
    outcome = capsys.readouterr().out
    assert "success" in outcome


def test_the_demo_runs_the_commands_the_manual_lists():
    """`make demo`'s commands are the ones Getting started lists, the free drawer the
    README's 200 drawers."""
    root = README.parent
    recipe = re.search(r"^demo:.*?\n((?:\t.*\n)+)", (root / "Makefile").read_text(), re.M)
    made = [line.strip().replace("$(DD)", "darkdrawer").replace("$(OUT)", "runs/demo")
            for line in recipe.group(1).splitlines() if "$(DD)" in line]
    manual = (root / "docs" / "getting-started.md").read_text()
    listed = re.search(r"`make demo` runs.*?```bash\n(.*?)```", manual, re.S).group(1)
    assert made == listed.strip().splitlines()
    assert "retrieve --mode free --p 3 --trials 200" in "\n".join(made)
