"""tune-grasp and grasp-score decide the same on one process, two worker processes and Ray.

Each placement is seeded by its own coordinates (tune._placements) and every worker grasps
from the same snapshot, so the search's scores, its chosen grasp and a grasp's scores must
be equal, number for number, however the placements are spread. The settings are the
smallest that spread placements over two workers and still give unequal scores (measured:
seed 1 gives search scores 0, 1/3 and 2/3 for the clamped mode, so a worker that grasped
from another state would change them).
"""

import json

import pytest

from darkdrawer.cli import main
from darkdrawer.drawer.policy import tuned_grasp
from darkdrawer.drawer.tune import TOP, score_grasp, tune_grasp
from darkdrawer.jsonio import dumps_json
from darkdrawer.objects import load_object_set
from darkdrawer.options import RunOptions

# each a second run of the search on worker processes (the drawer's, the store's and Table 2's
# worker tests stay in make test): make test-heavy, which .ci/run runs
pytestmark = pytest.mark.heavy
OBJECTS = load_object_set("default")
TUNE = {"mode": "clamped", "candidates": 4, "trials": 3, "confirm": 2, "rounds": 1, "seed": 1,
        "progress": False}
SCORE = {"mode": "free", "trials": 4, "seed": 2, "progress": False}


@pytest.fixture(scope="module")
def tuned():
    """The search on this process (the reference) and on two worker processes."""
    return [tune_grasp(OBJECTS, options=RunOptions(workers=w), **TUNE) for w in (1, 2)]


@pytest.fixture(scope="module")
def scored():
    """The free mode's grasp scored on this process and on two worker processes."""
    return [score_grasp(OBJECTS, tuned_grasp("free"), options=RunOptions(workers=w),
                        **SCORE) for w in (1, 2)]


@pytest.mark.rounding
def test_the_search_is_the_same_on_two_workers(tuned):
    one, two = tuned
    assert one == two
    search = [c["success"] for c in one["candidates"]]
    # unequal, so that the test can fail: scores are outcomes after contact (0, 1/3, 2/3 on an
    # AVX-512 Xeon; unequal on an AVX2 EPYC and under capped kernels too)
    assert len(search) == 4 + 2 and len(set(search)) > 1, search
    confirmed = [c for c in one["candidates"] if c["confirm_success"] is not None]
    best = max(c["confirm_success"] for c in confirmed)  # ties go to the better search score
    assert one["confirm_success"] == best and len(confirmed) == TOP  # of the 6 tried
    assert one["grasp"] in [c["grasp"] for c in confirmed if c["confirm_success"] == best]


def test_a_grasp_scores_the_same_on_two_workers(scored):
    one, two = scored
    assert one == two
    assert one["success_first_attempt"] <= one["success_within_attempts"]


def _cli(capsys, args: list[str]) -> dict:
    assert main(args) == 0
    return json.loads(capsys.readouterr().out)


def test_both_commands_on_ray_decide_as_one_process(tuned, scored, capsys):
    """The commands with --executor ray (a local Ray of 2 CPUs): the same JSON, number for
    number, as the library on one process."""
    ray = pytest.importorskip("ray", reason='the Ray executor needs: pip install '
                                            '"darkdrawer[ray]"')
    ray.init(num_cpus=2, logging_level="warning")
    try:
        ray_args = ["--executor", "ray", "--workers", "2", "--json"]
        tune_args = ["tune-grasp", "--mode", "clamped", "--candidates", "4", "--trials", "3",
                     "--confirm", "2", "--rounds", "1", "--seed", "1", *ray_args]
        score_args = ["grasp-score", "--mode", "free", "--trials", "4", "--seed", "2",
                      *ray_args]
        assert _cli(capsys, tune_args) == json.loads(dumps_json(tuned[0]))
        assert _cli(capsys, score_args) == json.loads(dumps_json(scored[0]))
    finally:
        ray.shutdown()
