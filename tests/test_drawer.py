"""The drawer: reachable layout, dataset-faithful clamped exploration, a retrieval, bad inputs."""

import mujoco
import numpy as np
import pytest

from darkdrawer import drawer
from darkdrawer.objects import ObjectSet, load_object_set
from darkdrawer.sim import hand, render, routine, scene, simulate

OBJECTS = load_object_set("default")
PAIR = ObjectSet("pair", (OBJECTS["can"], OBJECTS["star"]))  # two very different objects


class TemplateIdentifier:
    """A stand-in identifier that needs no simulation: fixed templates, identity embedding."""

    def __init__(self, templates: np.ndarray):
        self.templates = templates

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        return np.repeat(self.templates[:1], len(images), axis=0)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        return touch.mean(axis=1)  # (B, T, 19) -> (B, 19)


def test_every_compartment_is_reachable_with_the_routine_and_the_grasp():
    lo = np.array([drawer.DRAWER_SLIDE_RANGE[s][0] for s, _ in hand.SLIDES])
    hi = np.array([drawer.DRAWER_SLIDE_RANGE[s][1] for s, _ in hand.SLIDES])
    d = drawer.Drawer([OBJECTS["cube"]] * 6, list(range(6)), scene.random_poses(
        np.random.default_rng(0), 6))
    for i in range(6):
        for seg in drawer.explore(d, i, drawer.rest_pose()) + drawer.grasp(
                d, i, drawer.rest_pose()):
            slides = seg.ctrl[:, drawer.SLIDES]
            assert (slides >= lo - 1e-9).all() and (slides <= hi + 1e-9).all(), (i, seg.name)
    assert drawer.path_order([5, 0, 3, 2]) == [0, 2, 5, 3]
    assert len(set(map(tuple, drawer.compartment_centres()))) == drawer.MAX_OBJECTS


def test_clamped_exploration_reproduces_the_dataset():
    """Exploring each of six compartments: the clamp holds throughout, the hand feels only the
    object (never the drawer or a neighbour), and the averaged touch matches the exploration
    scene's in the same pose."""
    names = ["bowl", "teapot", "banana", "vase", "cylinder_lying", "remote"]  # the widest
    d = drawer.Drawer([OBJECTS[n] for n in names], list(range(6)),
                      scene.random_poses(np.random.default_rng(4), 6))
    data = mujoco.MjData(d.model)
    d.reset(data)
    m, cur, errors = d.model, drawer.rest_pose(), []
    for i in range(6):
        others = np.isin(m.geom_bodyid, [b for j in range(6) if j != i
                                         for b in (d.bodies[j], d.twins[j])]
                         + [m.body("drawer").id])
        path = drawer.explore(d, i, cur)
        drawer.run(d, data, path[:-1])
        cur = path[-1].ctrl[-1]
        pose = data.joint(f"held_{i}_ball").qpos.copy()
        assert d.state[i] == drawer.HOLDING and (np.delete(d.state, i) != drawer.HOLDING).all()
        total, foreign, felt = np.zeros(19), 0, 0
        for ctrl in path[-1].ctrl:
            d.step(data, ctrl)
            assert d.state[i] == drawer.HOLDING
            total += data.sensordata
            g1, g2 = data.contact.geom1[:data.ncon], data.contact.geom2[:data.ncon]
            with_hand = d._hand_geom[g1] | d._hand_geom[g2]
            foreign += int((with_hand & (others[g1] | others[g2])).sum())
            felt += int(with_hand.sum())
        assert felt > 100 and foreign == 0, f"{names[i]}: the hand touched something else"
        ref = simulate.touch_loop(scene.build_model(d.objects[i]), pose[None],
                                  routine.controls())[0].mean(axis=0)
        errors.append(np.linalg.norm(total / len(path[-1].ctrl) - ref) / np.linalg.norm(ref))
    assert np.mean(errors) < 0.1 and max(errors) < 0.3, errors
    # the hand leaving lowers the last object back where it rested, then lets go
    drawer.run(d, data, [drawer.move("up", cur, (0, 0, 0), 0.25),
                         drawer.Segment("wait", np.repeat(drawer.rest_pose()[None], 80, 0))])
    assert (d.state == drawer.OFF).all() and not data.eq_active[d.eqs].any()
    assert all(d.in_drawer(data, i) and d.lowest_point(data, i) < 0.01 for i in range(6))


def test_scripted_retrieval_lifts_the_right_object(tmp_path):
    oracle = drawer.OracleIdentifier(PAIR, episodes=2, gallery=12)
    assert list(oracle.recognise(np.stack([
        drawer.query_image(o, scene.z_rotation(a)) for o, a in
        ((PAIR["can"], 0.3), (PAIR["star"], 1.1), (PAIR["star"], 4.0))]))) == [0, 1, 1]
    result = drawer.retrieve(PAIR, oracle, p=2, split="novel", target="star", trials=1,
                             seed=0, progress=False, video=tmp_path / "retrieval")
    (decision,) = result["decisions"]
    assert decision["target"] == "star" and decision["chosen"] == "star"
    assert decision["identified"] and decision["grasped"] and decision["success"]
    assert result["identification_accuracy"] == 1.0 and result["overall_success"] == 1.0
    assert result["video"].endswith((".mp4", ".gif"))
    import imageio.v2 as imageio

    frames = imageio.mimread(result["video"], memtest=False)
    assert len(frames) > 100 and frames[0].shape == (*render.VIDEO_SIZE[::-1], 3)
    assert (frames[0][10:20, -20:-10] == frames[-1][10:20, -20:-10]).all()  # the inset


def test_bad_inputs_fail_clearly():
    ident = TemplateIdentifier(np.ones((1, 19)))
    for bad in (np.zeros((32, 32), np.uint8), np.zeros((64, 64), np.float32),
                np.zeros((64, 64, 3), np.uint8)):
        with pytest.raises(ValueError, match=r"\(64, 64\) uint8"):
            drawer.retrieve(PAIR, ident, p=2, query=bad, progress=False)
    with pytest.raises(ValueError, match="available: .*bowl"):
        drawer.retrieve(OBJECTS, ident, target="no_such_thing", progress=False)
    with pytest.raises(ValueError, match="'train' split"):
        drawer.retrieve(OBJECTS, ident, target="mug", split="novel", progress=False)
    for p in (1, 7):
        with pytest.raises(ValueError, match="between 2 and 6"):
            drawer.retrieve(OBJECTS, ident, p=p, progress=False)
    with pytest.raises(ValueError, match="more than the 2 objects"):
        drawer.retrieve(PAIR, ident, p=3, progress=False)
    with pytest.raises(ValueError, match="trials"):
        drawer.retrieve(PAIR, ident, p=2, trials=0, progress=False)
    assert drawer.check_images(np.zeros((2, render.IMAGE_SIZE, render.IMAGE_SIZE),
                                        np.uint8)).shape == (2, 64, 64)


def test_choice_is_the_nearest_embedded_touch():
    ident = TemplateIdentifier(np.array([[1.0, 0.0] + [0.0] * 17]))
    touch = np.zeros((3, 4, 19))  # three explorations of four steps
    touch[2, :, 0] = 0.9
    chosen, dist = drawer.choose(ident, np.zeros((64, 64), np.uint8), touch)
    assert chosen == 2 and dist.shape == (3,) and dist[2] == pytest.approx(0.1)
    with pytest.raises(ValueError, match=r"per-step \(B, T, 19\)"):
        drawer.choose(ident, np.zeros((64, 64), np.uint8), touch.mean(axis=1))


def test_ten_retrievals_by_touch_beat_chance_by_far():
    """Ten drawers of two of three distinct objects: a random choice passes with p = 1 %."""
    trio = ObjectSet("trio", tuple(OBJECTS[n] for n in ("can", "star", "bowl")))
    oracle = drawer.OracleIdentifier(trio, episodes=2, gallery=12)
    result = drawer.retrieve(trio, oracle, p=2, split="novel", trials=10, progress=False)
    assert result["identification_accuracy"] >= 0.9, result["decisions"]
    assert result["overall_success"] >= 0.8
