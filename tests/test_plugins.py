"""Methods as plug-ins: an installed package's ``darkdrawer.methods`` entry point is served.

The example plug-in (examples/plugin) is pip-installed into a temporary folder, never into the
environment, and found there through its entry point by a darkdrawer run with that folder on
its path: `darkdrawer methods` lists it and the method contract passes for it. Broken plug-ins
are real distributions written into a folder on sys.path: each is named in its refusal.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import darkdrawer
import tests.test_method_contract as contract
from darkdrawer.methods import registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin"
BUILT_IN = [m.name for m in registry.BUILT_IN]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The example plug-in pip-installed (no dependencies, no index) into a temporary folder."""
    tmp = tmp_path_factory.mktemp("plugin")
    source = tmp / "source"  # a copy: the build leaves build/ and *.egg-info beside its source
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--no-build-isolation", "--target", str(tmp / "site"), str(source)],
                   check=True)
    return tmp / "site"


def _run(args: list[str], *path: Path) -> subprocess.CompletedProcess:
    """``python args`` from the checkout with ``path`` and this darkdrawer first on its path."""
    here = str(Path(darkdrawer.__file__).parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [*map(str, path), here, os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.heavy  # a distribution pip-installed, then the CLI in a new interpreter
def test_darkdrawer_methods_lists_the_installed_plugin_after_the_built_ins(site):
    done = _run(["-m", "darkdrawer.cli", "methods", "--json"], site)
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [r["name"] for r in rows] == [*BUILT_IN, "linear"]
    assert rows[-1]["kind"] == "method" and rows[-1]["summary"].startswith("Example plug-in")


@pytest.mark.heavy
def test_the_method_contract_passes_for_the_plugin_through_its_entry_point(site):
    done = _run(["-m", "pytest", "tests/test_method_contract.py", "-k", "linear", "-n", "0",
                 "-p", "no:cacheprovider", "-rA", "-q"], site)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    passed = {line.split("::")[1] for line in done.stdout.splitlines()
              if line.startswith("PASSED tests/test_method_contract.py::")}
    assert passed == {f"{name}[linear]" for name in dir(contract) if name.startswith("test_")}


def _distribution(where: Path, dist: str, points: dict[str, str], module: str = "") -> None:
    """A distribution ``dist`` installed in ``where``: its entry points and a module of code."""
    info = where / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[darkdrawer.methods]\n" + "".join(f"{k} = {v}\n" for k, v in points.items()))
    if module:
        (where / f"{dist.replace('-', '_')}.py").write_text(textwrap.dedent(module))


ANOTHER_PAPER = """
    from darkdrawer.methods.paper import PaperMethod
    class Renamed(PaperMethod):
        name = "{name}"
    METHOD = Renamed()
    """


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """A folder on sys.path to install broken distributions into (gone after the test, with the
    modules imported from it)."""
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    yield tmp_path
    for name in set(sys.modules) - before:
        if str(tmp_path) in (getattr(sys.modules[name], "__file__", None) or ""):
            del sys.modules[name]


def test_a_plugin_that_fails_to_import_is_skipped_with_a_warning_naming_it(installed):
    _distribution(installed, "broken-one", {"broken": "broken_one:METHOD"},
                  "raise ImportError('needs a package that is not installed')\n")
    _distribution(installed, "fine-one", {"fine": "fine_one:METHOD"},
                  ANOTHER_PAPER.format(name="fine"))
    with pytest.warns(registry.PluginWarning) as caught:
        methods = registry.discover()
    (warning,) = caught
    assert str(warning.message) == (
        "plug-in method skipped: entry point 'broken' = 'broken_one:METHOD' of distribution "
        "'broken-one' failed to import: ImportError: needs a package that is not installed")
    assert list(methods) == [*BUILT_IN, "fine"]  # the rest stays usable


@pytest.mark.parametrize(("module", "refusal"), [
    ("METHOD = 3\n", "gives int 3, not a darkdrawer Method$"),
    ("from darkdrawer.methods.paper import PaperMethod as METHOD\n",
     "not a darkdrawer Method \\(a class: point the entry point at an instance\\)"),
    (ANOTHER_PAPER.format(name="paper"),
     "method name 'paper' is already taken by darkdrawer's built-in methods"),
    (ANOTHER_PAPER.format(name="a,b"), "its method's name 'a,b' is not a name --method can take"),
], ids=["not-a-method", "a-class", "a-built-in-name", "a-bad-name"])
def test_a_plugin_that_gives_no_usable_method_is_refused_by_name(installed, module, refusal):
    _distribution(installed, "bad-one", {"bad": "bad_one:METHOD"}, module)
    with pytest.raises(registry.PluginError,
                       match="^entry point 'bad' = 'bad_one:METHOD' of distribution 'bad-one'"):
        registry.discover()
    with pytest.raises(registry.PluginError, match=refusal):
        registry.discover()


def test_two_plugins_of_one_name_are_refused_naming_both(installed):
    _distribution(installed, "first-one", {"mine": "first_one:METHOD"},
                  ANOTHER_PAPER.format(name="mine"))
    _distribution(installed, "second-one", {"also-mine": "first_one:METHOD"})
    with pytest.raises(registry.PluginError) as refused:
        registry.discover()
    assert str(refused.value) == (
        "entry point 'also-mine' = 'first_one:METHOD' of distribution 'second-one': method name "
        "'mine' is already taken by entry point 'mine' = 'first_one:METHOD' of distribution "
        "'first-one'")


@pytest.mark.heavy  # the CLI in a new interpreter
def test_the_cli_refuses_a_clashing_plugin_with_one_clear_error(tmp_path):
    _distribution(tmp_path, "clash-one", {"clash": "clash_one:METHOD"},
                  ANOTHER_PAPER.format(name="joint"))
    done = _run(["-m", "darkdrawer.cli", "methods"], tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == (
        "darkdrawer methods: error: entry point 'clash' = 'clash_one:METHOD' of distribution "
        "'clash-one': method name 'joint' is already taken by darkdrawer's built-in methods\n")
