"""The drawer: reachable layout, dataset-faithful clamped exploration, a retrieval, bad inputs."""

import contextlib
import functools

import mujoco
import numpy as np
import pytest

from darkdrawer import drawer
from darkdrawer.drawer.layout import PITCH, SLIDE_Z
from darkdrawer.drawer.scene import FINGER_MCP, LIFT_INTENT
from darkdrawer.objects import ObjectSet, load_object_set
from darkdrawer.options import RunOptions
from darkdrawer.sim import hand, primitives, render, routine, scene, simulate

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


def hand_in(d, data, trial=None, cls=drawer.Hand, on_step=None):
    """The agent's Hand in drawer ``d`` (its reset ``data``), through the env started there."""
    env, obs = drawer.DrawerRetrievalEnv.around(d, data, trial)
    return cls(env, obs, on_step)


class CheckedHand(drawer.Hand):
    """The agent's hand, asserting that every target stays inside the drawer's slide travel."""

    LO = np.array([drawer.DRAWER_SLIDE_RANGE[s][0] for s, _ in hand.SLIDES]) - 1e-9
    HI = np.array([drawer.DRAWER_SLIDE_RANGE[s][1] for s, _ in hand.SLIDES]) + 1e-9

    def step(self, ctrl):
        slides = ctrl[drawer.SLIDES]
        assert (slides >= self.LO).all() and (slides <= self.HI).all(), slides
        return super().step(ctrl)


@pytest.mark.parametrize("mode", drawer.MODES)
def test_every_compartment_is_searched_and_empty_ones_are_felt_empty(mode):
    """Two objects in six compartments: the agent explores both, feels the other four empty by
    touch alone, and grasps each without leaving its slides' travel: they lie in opposite
    corner compartments, off centre, the farthest its slides reach on both axes (the middle
    column lies between them)."""
    cfg = drawer.DrawerConfig(mode=mode)
    corners = [drawer.MAX_OBJECTS - 1, 0]  # the last row's last compartment, the first row's first
    d = drawer.Drawer([OBJECTS["cube"], OBJECTS["remote"]], corners,
                      scene.random_poses(np.random.default_rng(0), 2), cfg,
                      offsets=np.array([[0.02, -0.02], [-0.025, 0.015]]))
    data = mujoco.MjData(d.model)
    d.reset(data)
    agent = drawer.Agent(hand_in(d, data, cls=CheckedHand), cfg)
    found = agent.search()
    assert [f.compartment for f in found] == drawer.path_order()
    assert sorted(f.compartment for f in found if f.touch is not None) == sorted(corners)
    assert all(f.touch.shape == (routine.DEFAULT_STEPS, 19) for f in found if f.touch is not None)
    for f in found:
        if f.touch is not None:
            agent.retrieve(f)
    assert drawer.path_order([5, 0, 3, 2]) == [0, 2, 5, 3]
    assert len(set(map(tuple, drawer.compartment_centres()))) == drawer.MAX_OBJECTS


def test_the_clamp_rule_reads_the_targets_as_mujoco_applies_them():
    """A grip that lifts hands a held object back even when a finger's target lies beyond
    its ctrlrange: MuJoCo clamps the target, and the clamp rule reads it clamped."""
    d = drawer.Drawer([OBJECTS["can"]], [0], scene.random_poses(np.random.default_rng(0), 1))
    data = mujoco.MjData(d.model)
    d.reset(data)
    drawer.Agent(hand_in(d, data)).dock(0)
    assert d.state[0] == drawer.HOLDING
    lo, hi = d.model.actuator_ctrlrange.T
    ctrl = data.ctrl.copy()
    ctrl[FINGER_MCP] = hi[FINGER_MCP]
    ctrl[FINGER_MCP[-1]] = lo[FINGER_MCP[-1]] - 10.0  # acts as lo: the grip's mean stays >= 1
    ctrl[SLIDE_Z] += 2 * LIFT_INTENT
    d.step(data, ctrl)
    assert d.state[0] == drawer.OFF  # released: the object is the hand's


def test_clamped_exploration_reproduces_the_dataset():
    """Exploring each of six compartments: the clamp holds throughout, the hand feels only the
    object (never the drawer or a neighbour), and the averaged touch matches the exploration
    scene's in the same pose."""
    names = ["bowl", "teapot", "banana", "vase", "cylinder_lying", "remote"]  # the widest
    d = drawer.Drawer([OBJECTS[n] for n in names], list(range(6)),
                      scene.random_poses(np.random.default_rng(4), 6))
    data = mujoco.MjData(d.model)
    d.reset(data)
    m, errors = d.model, []
    agent = drawer.Agent(hand_in(d, data))
    for i in range(6):
        others = np.isin(m.geom_bodyid, [b for j in range(6) if j != i
                                         for b in (d.bodies[j], d.twins[j])]
                         + [m.body("drawer").id])
        dock = agent.dock(i)
        pose = data.joint(f"held_{i}_ball").qpos.copy()
        assert d.state[i] == drawer.HOLDING and (np.delete(d.state, i) != drawer.HOLDING).all()
        ctrl = routine.controls()
        ctrl[:, drawer.SLIDES] += dock
        total, foreign, felt = np.zeros(19), 0, 0
        for c in ctrl:
            d.step(data, c)
            assert d.state[i] == drawer.HOLDING
            total += data.sensordata
            g1, g2 = data.contact.geom1[:data.ncon], data.contact.geom2[:data.ncon]
            with_hand = d._hand_geom[g1] | d._hand_geom[g2]
            foreign += int((with_hand & (others[g1] | others[g2])).sum())
            felt += int(with_hand.sum())
        agent.cur = ctrl[-1]
        # hand contacts over the routine: 938 (remote) to 1440 (vase) measured
        assert felt > 800 and foreign == 0, f"{names[i]}: the hand touched something else"
        ref = simulate.touch_loop(scene.build_model(d.objects[i]), pose[None],
                                  routine.controls())[0].mean(axis=0)
        errors.append(np.linalg.norm(total / len(ctrl) - ref) / np.linalg.norm(ref))
    # measured: mean 0.023, largest 0.087 (remote; bowl, teapot, banana and cylinder_lying
    # below 2e-6): the bounds are 1.5x those
    assert np.mean(errors) < 0.035 and max(errors) < 0.13, errors
    # the hand leaving lowers the last object back where it rested, then lets go
    agent.go((0, 0, 0), 0.25, drawer.rest_pose())
    agent.rest(80)
    assert (d.state == drawer.OFF).all() and not data.eq_active[d.eqs].any()
    assert all(d.in_drawer(data, i) and d.lowest_point(data, i) < 0.01 for i in range(6))


def _scripted_retrieval(**film) -> dict:
    """One drawer of the pair, the star asked for by its picture (pixel templates)."""
    oracle = drawer.PixelTemplateIdentifier(PAIR, episodes=2, gallery=12)
    assert list(oracle.recognise(np.stack([
        drawer.query_image(o, scene.z_rotation(a)) for o, a in
        ((PAIR["can"], 0.3), (PAIR["star"], 1.1), (PAIR["star"], 4.0))]))) == [0, 1, 1]
    return drawer.retrieve(PAIR, oracle, p=2, split="novel", target="star", trials=1, seed=0,
                           progress=False, **film)


@pytest.mark.rounding
def test_scripted_retrieval_lifts_the_right_object():
    result = _scripted_retrieval()
    (decision,) = result["decisions"]
    # an outcome after contact, on a case far from any edge: it held on an AVX-512 Xeon, an AVX2
    # EPYC and the EPYC under capped kernels (scripts/capped-kernels.sh), as make test-rounding
    # checks again
    assert decision["target"] == "star" and decision["chosen"] == "star"
    assert decision["identified"] and decision["grasped"] and decision["success"]
    assert decision["empty_correct"] and len(decision["felt_empty"]) == 4
    assert result["identification_accuracy"] == 1.0 and result["overall_success"] == 1.0


@pytest.mark.heavy
def test_a_filmed_retrieval_is_the_same_trial_on_film(tmp_path):
    """Filmed, the same trial (filming changes no decision): a frame at the start and every
    VIDEO_STRIDE steps, the query inset in its corner, the distances' chart once decided."""
    result = _scripted_retrieval(video=tmp_path / "retrieval")
    (decision,) = result["decisions"]
    assert result["decisions"] == _scripted_retrieval()["decisions"]
    assert result["video"].endswith((".mp4", ".gif"))
    import imageio.v2 as imageio

    frames = imageio.mimread(result["video"], memtest=False)
    # a frame at the start and every VIDEO_STRIDE steps: 539 of 4308 steps measured
    assert len(frames) == 1 + decision["sim_steps"] // drawer.retrieval.VIDEO_STRIDE
    assert frames[0].shape == (*render.VIDEO_SIZE[::-1], 3)
    # the query inset stays put (measured: 1 grey level apart, the video's encoding) and its
    # white border's row is white (255 measured)
    inset = [f[10:20, -20:-10].astype(int) for f in (frames[0], frames[-1])]
    assert np.abs(inset[0] - inset[1]).max() < 12 and frames[-1][7, -100:-10].min() > 200
    top, left, width, height = drawer.retrieval.BARS  # the distances' chart, once decided
    bar = frames[-1][top:top + 2 * (height + 4), left:left + width].astype(int)  # green: 143
    assert (bar[..., 1] - bar[..., 0] > 80).any() and not frames[0][top:top + height, left].any()


TRIO = ObjectSet("trio", tuple(OBJECTS[n] for n in ("can", "star", "bowl")))
TRIO_TRIAL = drawer.sample_trial(TRIO.names, 3, np.random.default_rng(3))  # compartments 0, 5, 4
REVERSED = slice(None, None, -1)


def _decision(names, compartments, poses, cfg, offsets=None, moved_from=None,
              grasp: bool = True) -> dict:
    """What the agent does in a drawer of TRIO's ``names`` listed in ``compartments``: search,
    choose (a fixed template), grasp (unless not ``grasp``). ``moved_from`` (a Drawer): before
    settling, every object is put where that drawer's object of the same name starts (qpos),
    whatever the lists say."""
    d = drawer.Drawer([TRIO[n] for n in names], list(compartments), poses, cfg, offsets)
    data = mujoco.MjData(d.model)
    qpos = None
    if moved_from is not None:
        qpos = d.model.qpos0.copy()
        for j, obj in enumerate(d.objects):
            i = [o.name for o in moved_from.objects].index(obj.name)
            for ours, theirs in ((d.free_pos, moved_from.free_pos),
                                 (d.free_quat, moved_from.free_quat)):
                qpos[ours[j]] = moved_from.model.qpos0[theirs[i]]
    d.reset(data, qpos)
    agent = drawer.Agent(hand_in(d, data), cfg)
    pick, distances = agent.decide(TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None]))
    found = agent.found
    attempts = agent.retrieve(pick) if grasp else None
    lifted = [d.objects[j].name for j in range(3) if d.retrieved(data, j)]
    return {"drawer": d, "chosen": pick.compartment, "distances": distances,
            "felt_empty": sorted(f.compartment for f in found if f.touch is None),
            "touch": {f.compartment: f.touch for f in found if f.touch is not None},
            "attempts": attempts, "lifted": lifted, "steps": agent.hand.steps}


@functools.cache
def _reversed_decision(mode: str) -> dict:
    """``_decision`` in TRIO_TRIAL's drawer with every list reversed (two tests read it)."""
    t = TRIO_TRIAL
    return _decision(t.objects[REVERSED], t.compartments[REVERSED], t.poses[REVERSED],
                     drawer.DrawerConfig(mode=mode), t.offsets[REVERSED])


@pytest.mark.parametrize(("mode", "tolerance"), [("clamped", 0.03), ("free", 1e-3)])
def test_the_decision_does_not_depend_on_how_the_simulator_lists_the_objects(mode, tolerance):
    """The same physical drawer with its objects' bodies, names, geoms and colours in reverse
    order: the same compartments felt empty, the same choice, the same object lifted out. The
    contacts come in another order, so the explored touch's distances agree to ``tolerance``
    (relative), not bit for bit: measured 0.9 % (clamped) and 2.3e-5 (free) on this drawer."""
    cfg = drawer.DrawerConfig(mode=mode)
    t = TRIO_TRIAL
    listed = _decision(t.objects, t.compartments, t.poses, cfg, t.offsets)
    reverse = _reversed_decision(mode)
    for key in ("chosen", "felt_empty", "attempts", "lifted"):
        assert listed[key] == reverse[key], key
    assert listed["felt_empty"] == [1, 2, 3] and len(listed["lifted"]) == 1
    for c, x in listed["distances"].items():
        assert reverse["distances"][c] == pytest.approx(x, rel=tolerance), c


def test_the_free_decision_follows_where_the_objects_lie_not_the_simulators_lists():
    """A drawer whose lists (compartments, body positions in the model) say the objects lie in
    the three empty compartments, but whose objects are put by their free joints where another
    drawer has them: the agent's every touch, distance, choice and grasp are bit for bit those
    of the drawer built with them there; left where the lists say, it decides otherwise."""
    cfg = drawer.DrawerConfig(mode="free")
    t = TRIO_TRIAL
    names, poses = t.objects[REVERSED], t.poses[REVERSED]
    empty = [c for c in range(drawer.MAX_OBJECTS) if c not in t.compartments]
    there = _reversed_decision("free")
    moved = _decision(names, empty, poses, cfg, moved_from=there["drawer"])
    assert moved["drawer"].compartments == empty
    assert not np.array_equal(moved["drawer"].model.body_pos[moved["drawer"].bodies],
                              there["drawer"].model.body_pos[there["drawer"].bodies])
    for key in ("chosen", "distances", "felt_empty", "attempts", "lifted", "steps"):
        assert moved[key] == there[key], key
    assert moved["touch"].keys() == there["touch"].keys() == set(t.compartments)
    for c, touch in there["touch"].items():
        np.testing.assert_array_equal(moved["touch"][c], touch)
    unmoved = _decision(names, empty, poses, cfg, grasp=False)
    assert unmoved["felt_empty"] == sorted(t.compartments) and unmoved["chosen"] in empty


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
    for bad, match in (({"margin": -0.1}, "margin is a relative distance"),
                       ({"explorations": 0}, "explorations must be"),
                       ({"budget": -1}, "budget is control steps"),
                       ({"touch_grasp": True}, "touch_grasp is the free mode's"),
                       ({"aim": "felt"}, "aim must be 'centre' in the clamped mode")):
        with pytest.raises(ValueError, match=match):
            drawer.retrieve(PAIR, ident, p=2, policy=drawer.Policy(
                drawer.get_mode("clamped"), drawer.tuned_grasp("clamped"), **bad), progress=False)
    with pytest.raises(ValueError, match="a free policy for the clamped drawer"):
        drawer.retrieve(PAIR, ident, p=2, policy=drawer.policy_for("free"), progress=False)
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


@pytest.mark.heavy  # a rate over ten trials; make test keeps the one scripted retrieval above
@pytest.mark.rounding
def test_ten_retrievals_by_touch_beat_chance_by_far():
    """Ten drawers of two of three distinct objects: a random choice passes with p = 1 %."""
    trio = ObjectSet("trio", tuple(OBJECTS[n] for n in ("can", "star", "bowl")))
    oracle = drawer.PixelTemplateIdentifier(trio, episodes=2, gallery=12)
    result = drawer.retrieve(trio, oracle, p=2, split="novel", trials=10, progress=False)
    # measured (seed 0): identified 9 of 10, retrieved 9 of 10, every empty compartment felt
    # empty; floors: no miss more in identification (p = 1 % by chance), one more grasp miss
    assert result["identification_accuracy"] >= 0.9, result["decisions"]
    assert result["overall_success"] >= 0.8 and result["empty_recognised"] == 1.0


def test_trials_in_parallel_decide_as_one_process():
    """Two workers decide each trial, to its last step, as one process does, under the policy
    passed: two explorations, not the mode's five (which decide these drawers otherwise)."""
    ident = TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None])
    policy = drawer.policy_for("free", explorations=2)
    one, two = (drawer.retrieve(PAIR, ident, p=2, trials=2, seed=4, progress=False, policy=policy,
                                cfg=drawer.DrawerConfig(mode="free"),
                                options=RunOptions(workers=w)) for w in (1, 2))
    assert one["decisions"] == two["decisions"] and two["mode"] == "free"


def test_grasps_are_tuned_on_training_objects_by_a_command(tmp_path):
    out = tmp_path / "grasp.json"
    from darkdrawer.cli import main
    from darkdrawer.drawer import tune

    assert main(["tune-grasp", "--mode", "free", "--candidates", "2", "--trials", "2",
                 "--confirm", "1", "--workers", "1", "--out", str(out), "--json"]) == 0
    import json

    result = json.loads(out.read_text())
    assert result == json.loads(json.dumps(tune.tune_grasp(
        OBJECTS, "free", candidates=2, trials=2, confirm=1, progress=False)))
    assert result["objects"] == list(OBJECTS.split("train").names)
    assert len(result["candidates"]) == 2
    confirmed = [c for c in result["candidates"] if c["confirm_success"] is not None]
    assert result["confirm_success"] == max(c["confirm_success"] for c in confirmed)
    assert result["grasp"] in [c["grasp"] for c in confirmed
                               if c["confirm_success"] == result["confirm_success"]]
    assert drawer.load_grasp(out) == (drawer.MODES["free"], drawer.FreeGrasp(**result["grasp"]))
    with pytest.raises(ValueError, match="not a grasp"):
        (tmp_path / "bad.json").write_text("{}")
        drawer.load_grasp(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="missing dx, dy, dz"):
        (tmp_path / "bad.json").write_text(json.dumps({"kind": "clamped", "grasp": {}}))
        drawer.load_grasp(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="mode must be one of"):
        drawer.retrieve(PAIR, cfg=drawer.DrawerConfig(mode="loose"), progress=False)


@pytest.mark.rounding
def test_a_grasp_is_scored_on_any_objects_by_a_command(capsys):
    """grasp-score: drawers of a set's objects; retries never undo a first-attempt success."""
    import json

    from darkdrawer.cli import main
    from darkdrawer.drawer import tune

    assert main(["grasp-score", "--set", "procedural-val:4", "--trials", "1", "--workers", "1",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert len(result["objects"]) == 4 and result["attempts"] == drawer.policy_for("free").attempts
    assert result["grasp"] == drawer.tuned_grasp("free").to_json()
    assert result == json.loads(json.dumps(tune.score_grasp(
        load_object_set("procedural-val:4"), drawer.tuned_grasp("free"), "free", 1,
        progress=False)))
    # which trials succeed is an outcome after contact, and moves with the processor's
    # rounding (of 3 trials: 0 / 1 on an AVX-512 Xeon, 0 / 2 on an AVX2 EPYC): pinned here are
    # what holds everywhere, counts of 1 trial and retries that never undo a first success
    first, within = result["success_first_attempt"], result["success_within_attempts"]
    assert {first, within} <= {0, 1} and first <= within


@pytest.mark.parametrize("mode", drawer.MODES)
def test_a_tuning_grasp_from_its_snapshot_is_the_whole_trial(mode):
    """The tuner grasps from a snapshot taken once per placement: the same arrays as visiting,
    reaching and grasping in one run."""
    from darkdrawer.drawer import tune

    cfg = drawer.DrawerConfig(mode=mode)
    train = OBJECTS.split("train")
    (_, trial), = tune._placements(train.names, 1, 3, 0)
    d, data = drawer.trial_drawer(train, trial, cfg)
    body = hand_in(d, data, trial)
    agent = drawer.Agent(body, cfg)
    with contextlib.suppress(drawer.EpisodeOver):  # the env ends it at a success
        agent.grasp(agent.reach(agent.visit(trial.compartments[trial.target])))
    placement = tune.Placement(train, trial, cfg)
    replay = mujoco.MjData(placement.drawer.model)
    placement.drawer.restore(replay, placement.snap)
    again = drawer.Agent(hand_in(placement.drawer, replay, trial), cfg)
    again.cur = placement.cur
    with contextlib.suppress(drawer.EpisodeOver):
        again.grasp(placement.reach)
    assert np.array_equal(data.qpos, replay.qpos) and np.array_equal(data.qvel, replay.qvel)
    assert placement.grasp(drawer.tuned_grasp(mode)) == body.ended


@pytest.mark.parametrize("touch_grasp", [False, True], ids=["open-loop", "by-touch"])
def test_the_free_agent_grasps_again_while_its_hand_comes_up_empty(touch_grasp):
    """A grasp that never closes is tried the mode's attempts times and fails; the chosen one lifts
    a lying bottle at once (a training object). By touch, the empty hand never lifts and each
    attempt goes deeper than the one before."""
    import dataclasses

    from darkdrawer.drawer.agent import DEEPER, SHIFT

    cfg = drawer.DrawerConfig(mode="free")
    never = dataclasses.replace(drawer.tuned_grasp("free"), fingers=0.0, grip_abd=0.0,
                                grip_mcp=0.0, grip_pip=0.0, grip_dip=0.0, press=0.0)
    attempts = drawer.policy_for("free").attempts
    for grasp, tried, lifted in ((None, 1, True), (never, attempts, False)):
        d = drawer.Drawer([OBJECTS["bottle"]], [0], np.array([[1.0, 0.0, 0.0, 0.0]]), cfg)
        data = mujoco.MjData(d.model)
        d.reset(data)
        agent = drawer.Agent(hand_in(d, data), cfg, drawer.policy_for(
            "free", grasps=grasp and {"free": grasp}, touch_grasp=touch_grasp or None))
        assert agent.retrieve(agent.visit(0)) == tried
        assert d.retrieved(data, 0) == lifted
    if touch_grasp:  # each attempt moved from the one before, by SHIFT or DEEPER
        steps = [np.r_[b[0] - a[0], b[1] - a[1]]
                 for a, b in zip(agent.corrections[:-1], agent.corrections[1:], strict=True)]
        assert len(steps) == attempts
        assert all(np.isclose(np.linalg.norm(s[:2]), SHIFT) != np.isclose(s[2], DEEPER)
                   for s in steps)


def _hand_in_free_air() -> tuple:
    """The agent's hand and agent above a free drawer with one cube, at rest."""
    d = drawer.Drawer([OBJECTS["cube"]], [0], scene.random_poses(np.random.default_rng(0), 1),
                      drawer.DrawerConfig(mode="free"))
    data = mujoco.MjData(d.model)
    d.reset(data)
    body = hand_in(d, data)
    return body, drawer.Agent(body), d, data


def test_the_hands_own_model_is_the_simulated_hand():
    """HandModel, the agent's kinematics of the hand alone, puts the 19 sensors where the
    simulator has them (the drawer's hand, from the same joints), and Hand.pinch_point, the
    free grasp's kinematics, matches the simulated hand in free air."""
    body, agent, d, data = _hand_in_free_air()
    pre, grip, _ = drawer.tuned_grasp("free").poses()
    tips = [hand.TOUCH_SENSORS.index(f"S_{f}_distal") for f in ("thumb", "index", "middle")]
    sites = d.model.sensor_objid[[d.model.sensor(s).id for s in hand.TOUCH_SENSORS]]
    for pose in (pre, grip):
        agent.play(np.repeat(pose[None], 150, axis=0))
        mujoco.mj_kinematics(d.model, data)
        # float32 joints in the observation: measured 1.3e-8 m apart
        np.testing.assert_allclose(body.sensor_positions(), data.site_xpos[sites], atol=1e-6)
        thumb, index, middle = body.sensor_positions()[tips]
        felt = (thumb + (index + middle) / 2) / 2 - body.mount()
        # measured 0.5 um (pre) and 4.7 um (grip) in free air: the bound is 10x that
        assert np.abs(felt - body.pinch_point(pose)).max() < 5e-5, (felt, body.pinch_point(pose))


def test_the_claws_tips_are_where_the_agent_believes():
    """CLAW_TIPS, the agent's knowledge of its own locating pose, matches the hand's kinematics."""
    body, agent, _, _ = _hand_in_free_air()
    agent.rest(1)
    agent.play(np.repeat(agent.claw[None], 150, axis=0))
    tips = [hand.TOUCH_SENSORS.index(f"S_{f}_distal") for f in ("thumb", *hand.FINGERS)]
    offset = body.sensor_positions()[tips].mean(axis=0) - body.mount()
    # measured 3.8 mm (CLAW_TIPS is given to 1 mm): the bound is 1.5x that
    assert np.abs(offset - drawer.agent.CLAW_TIPS).max() < 0.006, offset


class StepOnly:
    """An env reduced to what a robot's policy has: its step. No simulator handle to read."""

    __slots__ = ("step",)

    def __init__(self, env):
        self.step = env.step


# every lever of the free agent at once: the felt aim, explorations until sure within a budget
# of steps, the touch grasp
LEVERS = {"aim": "felt", "explorations": 3, "budget": 20_000, "touch_grasp": True}
_OPEN = {"fingers": 0.0, "grip_abd": 0.0, "grip_mcp": 0.0, "grip_pip": 0.0, "grip_dip": 0.0}
_FREE = drawer.tuned_grasp("free")
# a free portfolio whose first grasp never closes; a clamped grasp that never closes, its
# attempts after the first the fallback's, a height-chosen pair
GRASPS = {"aim": "felt", "grasp": drawer.Portfolio((drawer.FreeGrasp(**{**_FREE.to_json(),
                                                                        **_OPEN}), _FREE))}
CLAMPED_MISS = {"grasp": drawer.Grasp(**{**drawer.tuned_grasp("clamped").to_json(), **_OPEN}),
                "fallback": drawer.ByHeight(_FREE, _FREE, 0.03)}


class FeltExplorer:
    """A closed-loop explorer (agent.Explorer): a press, then a grip where the last primitive
    felt something and a press beside it where it did not; four primitives at most."""

    def __init__(self):
        self.chosen = []

    def next(self, felt, steps_left):
        if len(felt) == 4 or steps_left < 25:
            return None
        touched = bool(felt) and felt[-1][1].sum() > 1.0
        self.chosen.append("grip" if touched else "press")
        return primitives.Primitive(self.chosen[-1], dx=0.01 * len(felt))


class ExploringTemplates(TemplateIdentifier):
    """The templates, with an explorer of its own (as a learned exploration's identifier)."""

    def __init__(self, templates):
        super().__init__(templates)
        self.explorer = FeltExplorer()


# the levers no rule kept (a portfolio, the in-hand aim, a learned explorer) are heavy checks
@pytest.mark.parametrize(("mode", "levers"), [
    pytest.param("clamped", {}, id="clamped"),
    pytest.param("clamped", CLAMPED_MISS, id="clamped-fallback"),
    pytest.param("free", {}, id="free"), pytest.param("free", LEVERS, id="free-levers"),
    pytest.param("free", GRASPS, id="free-portfolio", marks=pytest.mark.heavy),
    pytest.param("free", {"aim": "hand"}, id="free-in-hand", marks=pytest.mark.heavy),
    pytest.param("free", {"aim": "felt", "steps": 100}, id="free-explorer",
                 marks=pytest.mark.heavy)])
def test_the_agent_reaches_the_simulation_only_through_the_env(mode, levers):
    """The whole agent (search, choice, grasps) driven through nothing but ``env.step`` and the
    first observation decides exactly as ``run_trial``: an agent that read the simulator (an
    object's position, the clamps) would fail here for want of a handle; so with every lever
    of the free agent, and the grasps after a miss (a portfolio, the clamped fallback)."""
    cfg = drawer.DrawerConfig(mode=mode)
    policy = drawer.policy_for(mode, **levers)
    kind = ExploringTemplates if "steps" in levers else TemplateIdentifier
    ident = kind(np.linspace(0.0, 1.0, 19)[None])
    trial = TRIO_TRIAL
    env = drawer.DrawerRetrievalEnv(TRIO, split="all", p=None, cfg=cfg)
    obs, info = env.reset(options={"trial": trial})
    assert set(info) == {"docks", "centres", "steps", "searched"}
    # the fixed geometry the agent uses is what the env publishes, and the same for any drawer
    np.testing.assert_array_equal(info["centres"], drawer.compartment_centres())
    np.testing.assert_array_equal(info["docks"], [drawer.dock_slides(c, cfg) for c in range(6)])
    agent = drawer.Agent(drawer.Hand(StepOnly(env), obs), cfg, policy,
                         getattr(ident, "explorer", None))
    pick, distances = None, {}
    with contextlib.suppress(drawer.EpisodeOver):
        pick, distances = agent.decide(ident)
        agent.retrieve(pick)
    alone = drawer.retrieval.judge(trial, agent, pick, distances, env.outcome())
    assert alone == drawer.run_trial(TRIO, trial, None, ident, policy, cfg)
    assert alone["chosen_compartment"] in trial.compartments and alone["felt_empty"] == [1, 2, 3]
    if "steps" in levers:  # the explorer explored, closing its loop on what it felt
        assert {"press", "grip"} <= set(ident.explorer.chosen)
    if "grasp" in levers:  # the first grasp never closes: the attempts after it ran
        assert agent.attempts > 1


def test_a_steps_info_holds_no_ground_truth():
    """Two drawers of other objects in other places, the same actions: every step's info is the
    same (fixture geometry, the step count, the compartments searched by the hand's own slides)
    until the last step, which alone carries the outcome."""
    space = drawer.DrawerRetrievalEnv(p=3).action_space
    actions = np.random.default_rng(0).uniform(space.low, space.high, (30, 16)) * 0.2
    infos = []
    for seed in (0, 1):
        env = drawer.DrawerRetrievalEnv(p=3, mode="free", max_steps=30)
        _, first = env.reset(seed=seed)
        steps = [env.step(a.astype(np.float32)) for a in actions]
        infos.append([first] + [s[4] for s in steps])
        assert [s[3] for s in steps] == [False] * 29 + [True]
        assert env.outcome()["end"] == "time limit"
    a, b = infos
    assert a[-1]["outcome"]["objects"] != b[-1]["outcome"]["objects"]
    for x, y in zip(a[:-1], b[:-1], strict=True):
        assert set(x) <= {"docks", "centres", "steps", "searched", "unstable"}
        assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
    assert a[-1]["outcome"] == a[-1]["outcome"] | {"end": "time limit", "success": False}


def test_every_failure_has_its_cause():
    """The causes in their order, on hand-built decisions; a grasp that never closes is a
    missed grasp, counted (and filmed by video_failures)."""
    base = {"success": False, "identified": True, "chosen_compartment": 0, "end": None,
            "target_lifted": False}
    cases = [({"success": True}, None), ({"identified": False}, "wrong_compartment"),
             ({"identified": False, "end": "other"}, "wrong_compartment"),
             ({"chosen_compartment": None, "identified": False, "end": "other"}, "other_object"),
             ({"end": "time limit"}, "time_limit"), ({"end": "unstable"}, "unstable"),
             ({"target_lifted": True}, "dropped"), ({}, "missed")]
    assert [drawer.failure_cause(base | c) for c, _ in cases] == [c for _, c in cases]


def _never_grasping(tmp_path=None) -> dict:
    """Two clamped drawers whose one grasp never closes (filmed into ``tmp_path`` if given)."""
    import dataclasses

    never = dataclasses.replace(drawer.tuned_grasp("clamped"), fingers=0.0, grip_abd=0.0,
                                grip_mcp=0.0, grip_pip=0.0, grip_dip=0.0, dz=-0.02)
    return drawer.retrieve(PAIR, TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None]), p=2,
                           trials=2, seed=0, progress=False,
                           policy=drawer.policy_for("clamped", grasps={"clamped": never},
                                                    attempts=1),
                           video_failures=None if tmp_path is None else str(tmp_path))


@pytest.mark.rounding
def test_a_missed_grasp_is_counted():
    result = _never_grasping()
    causes = [d["cause"] for d in result["decisions"]]
    assert "missed" in causes and None not in causes
    assert result["failures"] == {c: causes.count(c) for c in drawer.CAUSES}
    lo, hi = result["intervals"]["overall_success"]
    assert result["overall_success"] == 0.0 and lo == 0.0 and hi == pytest.approx(0.6576, abs=1e-4)


@pytest.mark.heavy
def test_the_first_failure_of_each_cause_is_filmed(tmp_path):
    """video_failures films each cause's first failed trial again, deciding as it did."""
    result = _never_grasping(tmp_path)
    causes = [d["cause"] for d in result["decisions"]]
    first = causes.index("missed")
    assert result["failure_videos"]["missed"] == str(tmp_path / f"missed-trial{first}.mp4")
    assert (tmp_path / f"missed-trial{first}.mp4").stat().st_size > 1000
    assert set(result["failure_videos"]) == set(causes)


class Recording(TemplateIdentifier):
    """TemplateIdentifier, keeping every batch it is asked to embed."""

    def __init__(self, templates):
        super().__init__(templates)
        self.images, self.touch = [], []

    def embed_query(self, images):
        self.images.append(images)
        return super().embed_query(images)

    def embed_touch(self, touch):
        self.touch.append(np.array(touch))
        return super().embed_touch(touch)


@pytest.mark.parametrize("mode", drawer.MODES)
def test_the_touch_query_ceiling_asks_with_the_targets_own_touch(mode):
    """retrieve(touch_query=True): on the same drawers, the query is the target's touch from
    another exploration (seeded by the trial), embedded as touch; no image is embedded."""
    cfg = drawer.DrawerConfig(mode=mode)
    ident = Recording(np.linspace(0.0, 1.0, 19)[None])
    image = drawer.retrieve(PAIR, ident, p=2, target="star", trials=1, seed=3, progress=False,
                            cfg=cfg)
    asked_before = len(ident.touch)
    ceiling = drawer.retrieve(PAIR, ident, p=2, target="star", trials=1, seed=3,
                              progress=False, touch_query=True, cfg=cfg)
    assert ceiling["query"] == "touch" and image["query"] == "image"
    assert [d["objects"] for d in ceiling["decisions"]] == [d["objects"]
                                                            for d in image["decisions"]]
    assert len(ident.images) == 1  # the image run's query alone
    asked = ident.touch[asked_before]  # the ceiling run's first embedding: its query
    other = drawer.retrieval.other_exploration(PAIR["star"], drawer.policy_for(mode),
                                               np.random.default_rng([3, 0, 1]))
    np.testing.assert_array_equal(asked, other[None])
    with pytest.raises(ValueError, match="one or the other"):
        drawer.retrieve(PAIR, ident, p=2, query=np.zeros((64, 64), np.uint8), touch_query=True,
                        progress=False)


@functools.cache
def _free_decision(explorations: int, margin: float, budget: int | None = None) -> tuple:
    """The free agent's decision in TRIO_TRIAL's drawer (a fixed template): the chosen
    compartment, the distances, the steps it took and each compartment's explorations."""
    cfg = drawer.DrawerConfig(mode="free")
    d, data = drawer.trial_drawer(TRIO, TRIO_TRIAL, cfg)
    agent = drawer.Agent(hand_in(d, data), cfg, drawer.policy_for(
        "free", explorations=explorations, margin=margin, budget=budget))
    pick, distances = agent.decide(TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None]))
    return pick.compartment, distances, agent.hand.steps, sorted(agent.explorations)


def test_an_ambiguous_choice_explores_the_nearest_two_again():
    """The sequential decision: with the second nearest within the margin, the two nearest
    are explored again, up to ``explorations`` each, and their distances change (the mean of
    their explorations); the third's is unchanged. With no margin, or one exploration, the
    choice is the search's alone; with a budget of steps, no round starts once it is spent."""
    runs = {}

    def decide(explorations, margin, budget=None):
        return _free_decision(explorations, margin, budget)[1:]

    for explorations, margin in ((2, 0.0), (1, np.inf), (2, np.inf), (3, np.inf)):
        runs[explorations, margin] = decide(explorations, margin)
    (once, steps_once, counts), (alone, steps_alone, _) = runs[2, 0.0], runs[1, np.inf]
    assert (alone, steps_alone, counts) == (once, steps_once, [1, 1, 1])
    nearest = sorted(once, key=once.get)
    for n in (2, 3):
        more, steps_more, counts = runs[n, np.inf]
        assert [more[c] != once[c] for c in nearest] == [True, True, False]
        assert counts == [1, n, n]
        assert steps_more > steps_once + 2 * (n - 1) * routine.DEFAULT_STEPS
    # spent by the search: the search's choice; one step left after it: one round more
    assert decide(3, np.inf, budget=steps_once) == runs[1, np.inf]
    assert decide(3, np.inf, budget=steps_once + 1) == runs[2, np.inf]


class Emptying(drawer.Agent):
    """An agent whose drawer has each object taken out (put on the floor beside it) before
    every visit after its first ``keep`` visits."""

    def __init__(self, d, data, keep, *args):
        super().__init__(*args)
        self.d, self.data, self.keep, self.visits = d, data, keep, 0

    def visit(self, c):
        self.visits += 1
        if self.visits > self.keep:
            joint = self.d.model.joint(f"object_{self.d.compartments.index(c)}_free")
            self.data.qpos[joint.qposadr[0]:joint.qposadr[0] + 3] = (2.0 + c, 2.0, 0.5)
            self.data.qvel[joint.dofadr[0]:joint.dofadr[0] + 6] = 0.0
        return super().visit(c)


def test_a_compartment_felt_empty_again_is_explored_no_more():
    """Sequentially, a compartment felt empty on a re-visit keeps the explorations it had,
    its embedding their mean: three explorations allowed, the nearest two emptied after
    their second, decide as two explorations did."""
    cfg = drawer.DrawerConfig(mode="free")
    ident = TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None])
    runs = {}
    searched = drawer.MAX_OBJECTS + 2  # the search's visits (every compartment), 2 re-visits
    for explorations, keep in ((2, 99), (3, searched)):
        d, data = drawer.trial_drawer(TRIO, TRIO_TRIAL, cfg)
        agent = Emptying(d, data, keep, hand_in(d, data), cfg, drawer.policy_for(
            "free", explorations=explorations, margin=np.inf))
        pick, distances = agent.decide(ident)
        runs[explorations] = (pick.compartment, distances, sorted(agent.explorations))
    assert runs[3] == runs[2] and runs[2][2] == [1, 2, 2]


def test_an_object_felt_in_hand_is_lifted_inside_the_drawer_and_put_back():
    """The routine in hand: the can, grasped where the claw felt it, is touched through most
    of the routine, rises no more than the routine's lift (the env ends no episode: nothing is
    out), and lies in its compartment again afterwards, the hand away from it."""
    cfg = drawer.DrawerConfig(mode="free")
    d, data = drawer.trial_drawer(TRIO, TRIO_TRIAL, cfg)
    c = TRIO_TRIAL.compartments[TRIO_TRIAL.objects.index("can")]
    body = d.bodies[d.compartments.index(c)]
    rest, heights = data.xpos[body].copy(), []
    agent = drawer.Agent(hand_in(d, data, on_step=lambda: heights.append(data.xpos[body][2])),
                         cfg, drawer.policy_for("free", aim="hand"))
    touch = agent.feel_in_hand(agent.felt_reach(c, agent.locate(c)))
    assert touch.shape == (routine.DEFAULT_STEPS, 19) and not agent.hand.ended
    assert (touch.sum(axis=1) > 0.05).mean() > 0.9
    assert 0.0 < max(heights) - rest[2] < 1.5 * routine.HELD_LIFT
    after = data.xpos[body]
    assert after[2] < rest[2] + 0.01
    assert (np.abs(after[:2] - drawer.compartment_centres()[c]) < np.divide(PITCH, 2)).all()
    assert agent.hand.step(agent.cur).sum() == 0.0  # the hand has let go and lifted away


class HandTemplates(TemplateIdentifier):
    """A stand-in checker of touch felt in hand: templates, its checkpoint's aim "hand"."""

    checkpoint = {"aim": "hand"}


def test_the_in_hand_check_chooses_between_the_nearest_two_felt_in_hand():
    """With an in-hand check, the search's nearest two are felt in hand, and the checker's
    distances (to its template) choose between them, the search's distances unchanged;
    a checker of touch not felt in hand, the clamped mode and the touch-query ceiling are
    refused."""
    from darkdrawer.drawer.identify import InHandCheck

    cfg = drawer.DrawerConfig(mode="free")
    ident = TemplateIdentifier(np.linspace(0.0, 1.0, 19)[None])
    first, distances, _, _ = _free_decision(1, np.inf)  # one exploration each: no margin
    second = sorted(distances, key=distances.get)[1]
    d, data = drawer.trial_drawer(TRIO, TRIO_TRIAL, cfg)
    agent = drawer.Agent(hand_in(d, data), cfg, drawer.policy_for("free", explorations=1))
    checker = HandTemplates(np.zeros((1, 19)))
    pick, again = agent.decide(InHandCheck(ident, checker))
    assert again == distances and set(agent.checked) == {first, second}
    assert pick.compartment == min(agent.checked, key=agent.checked.get)
    with pytest.raises(ValueError, match="felt in hand"):
        InHandCheck(ident, TemplateIdentifier(np.zeros((1, 19))))
    clamped = drawer.DrawerConfig(mode="clamped")
    d, data = drawer.trial_drawer(TRIO, TRIO_TRIAL, clamped)
    with pytest.raises(ValueError, match="free mode's"):
        drawer.Agent(hand_in(d, data), clamped).decide(InHandCheck(ident, checker))
    with pytest.raises(ValueError, match="without the in-hand check"):
        drawer.retrieve(PAIR, InHandCheck(ident, checker), p=2, touch_query=True,
                        progress=False, cfg=cfg)


def test_a_free_grasps_attempts_follow_its_regrasp_rule(tmp_path):
    """"same" repeats the tuned grasp; "turn" and "vary" change the pronation, or the pinch
    point's height and place, attempt by attempt, and come back to the tuned grasp's numbers
    on the first attempt; the rule travels with the grasp's JSON."""
    import dataclasses
    import json

    from darkdrawer.drawer import grasping

    tuned = drawer.tuned_grasp("free")
    assert [tuned.attempt(k) for k in (1, 2, 7)] == [tuned] * 3
    turn, vary = (dataclasses.replace(tuned, regrasp=r) for r in ("turn", "vary"))
    assert [turn.attempt(k).wrist_pro - tuned.wrist_pro for k in range(1, 6)] == pytest.approx(
        list(grasping.TURNS))
    second = vary.attempt(2)
    assert vary.attempt(1) == vary and second.height == pytest.approx(tuned.height + 0.15)
    assert (second.dx, second.dy, second.wrist_pro) == (tuned.dx, tuned.dy, tuned.wrist_pro)
    assert vary.attempt(5).dy == pytest.approx(tuned.dy - 0.012)
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"mode": "free", "grasp": vary.to_json()}))
    assert drawer.load_grasp(path)[1].regrasp == "vary"
    with pytest.raises(ValueError, match="regrasp must be one of"):
        dataclasses.replace(tuned, regrasp="wiggle")


@pytest.mark.rounding
def test_a_free_portfolio_tries_its_grasps_in_turn(tmp_path):
    """A portfolio runs its grasps one an attempt, in turn: one that never closes, then the
    chosen grasp, lifts the lying bottle at the second attempt; it travels as a grasp JSON, and
    the clamped mode refuses it."""
    import dataclasses
    import json

    tuned = drawer.tuned_grasp("free")
    never = dataclasses.replace(tuned, fingers=0.0, grip_abd=0.0, grip_mcp=0.0, grip_pip=0.0,
                                grip_dip=0.0, press=0.0)
    portfolio = drawer.Portfolio((never, tuned))
    assert [portfolio.attempt(k) for k in (1, 2, 3)] == [never, tuned, never]
    cfg = drawer.DrawerConfig(mode="free")
    d = drawer.Drawer([OBJECTS["bottle"]], [0], np.array([[1.0, 0.0, 0.0, 0.0]]), cfg)
    data = mujoco.MjData(d.model)
    d.reset(data)
    agent = drawer.Agent(hand_in(d, data), cfg, drawer.policy_for("free",
                                                                  grasps={"free": portfolio}))
    assert agent.retrieve(agent.visit(0)) == 2 and d.retrieved(data, 0)
    path = tmp_path / "portfolio.json"
    path.write_text(json.dumps({"mode": "free", "grasp": portfolio.to_json()}))
    assert drawer.load_grasp(path) == (drawer.MODES["free"], portfolio)
    path.write_text(json.dumps({"mode": "clamped", "grasp": {
        **drawer.tuned_grasp("clamped").to_json(), "portfolio": []}}))
    with pytest.raises(ValueError, match="a portfolio grasp is the free mode's"):
        drawer.load_grasp(path)
    with pytest.raises(ValueError, match="runs a Grasp"):
        drawer.policy_for("clamped", grasps={"clamped": portfolio})
    with pytest.raises(ValueError, match="one or more free grasps"):
        drawer.Portfolio(())


def test_a_portfolio_adds_the_grasp_lifting_most_of_what_the_others_miss(tmp_path):
    """complement: each next grasp lifts the most placements the ones before it miss (ties: the
    most placements). tune-grasp --portfolio starts from the chosen grasp, and its coverage
    never falls; the clamped mode refuses it."""
    import json

    from darkdrawer.cli import main
    from darkdrawer.drawer import tune

    flags = np.array([[1, 1, 0, 0], [1, 1, 0, 1], [0, 0, 1, 1], [0, 1, 1, 0]], dtype=bool)
    assert tune.complement(flags, 0, 3) == [0, 2, 1]  # 2 lifts both that 0 misses; then most
    assert tune.complement(flags, 3, 9) == [3, 1, 0, 2]  # then a tie: the lowest index
    out = tmp_path / "portfolio.json"
    assert main(["tune-grasp", "--mode", "free", "--portfolio", "2", "--candidates", "2",
                 "--trials", "2", "--confirm", "1", "--workers", "1", "--out", str(out),
                 "--json"]) == 0
    _, portfolio = drawer.load_grasp(out)
    result = json.loads(out.read_text())
    assert portfolio.grasps[0] == drawer.tuned_grasp("free") and len(portfolio.grasps) == 2
    assert result["coverage"] == sorted(result["coverage"]) and len(result["coverage"]) == 2
    assert {2 * c for c in result["coverage"]} <= {0, 1, 2}
    assert main(["tune-grasp", "--mode", "clamped", "--portfolio", "2"]) == 2


def test_a_clamped_miss_is_grasped_again_as_the_free_mode_grasps():
    """Clamped, attempts after the first run the free mode's grasp where the claw feels the
    object the clamp let go; one attempt has no fallback, and the free mode refuses one."""
    import dataclasses

    assert drawer.policy_for("clamped", attempts=1).fallback is None
    assert drawer.policy_for("clamped").fallback == drawer.tuned_grasp("free")
    free_never = dataclasses.replace(drawer.tuned_grasp("free"), fingers=0.0, grip_abd=0.0,
                                     grip_mcp=0.0, grip_pip=0.0, grip_dip=0.0, press=0.0)
    policy = drawer.policy_for("clamped", attempts=3, grasps={"free": free_never})
    assert policy.fallback == free_never and policy.to_json()["fallback"]["fingers"] == 0.0
    with pytest.raises(ValueError, match="fallback is the clamped mode's"):
        drawer.policy_for("free", fallback=free_never)
    never = dataclasses.replace(drawer.tuned_grasp("clamped"), fingers=0.0, grip_abd=0.0,
                                grip_mcp=0.0, grip_pip=0.0, grip_dip=0.0)
    cfg = drawer.DrawerConfig(mode="clamped")
    d = drawer.Drawer([OBJECTS["bottle"]], [0], np.array([[1.0, 0.0, 0.0, 0.0]]), cfg)
    data = mujoco.MjData(d.model)
    d.reset(data)
    felt = []

    class Feeling(drawer.Agent):
        def felt_reach(self, c, top=None):
            felt.append(c)
            return super().felt_reach(c, top)

    agent = Feeling(hand_in(d, data), cfg, dataclasses.replace(policy, grasp=never))
    assert agent.retrieve(agent.visit(0)) == 3 and not d.retrieved(data, 0)
    assert felt == [0, 0]  # the two free attempts felt where the object lay


def test_a_height_chosen_grasp_takes_the_low_one_for_what_is_felt_low(tmp_path):
    """ByHeight runs its low grasp for an object felt below its height and the other above;
    tune-grasp --felt-below tunes on placements felt that low alone, pairs its best with the
    chosen grasp, and refuses a height no placement is felt below."""
    import dataclasses
    import json

    from darkdrawer.cli import main
    from darkdrawer.drawer.agent import Reach, free_attempt

    tuned = drawer.tuned_grasp("free")
    low = dataclasses.replace(tuned, height=0.2)
    pair = drawer.ByHeight(low, tuned, 0.03)
    at = np.zeros(2)
    assert [free_attempt(pair, 1, Reach(at=at, top=top)) for top in (0.02, 0.03, 0.1)] == [
        low, tuned, tuned]
    assert free_attempt(drawer.Portfolio((low, tuned)), 2, Reach(at=at, top=0.02)) == tuned
    path = tmp_path / "pair.json"
    path.write_text(json.dumps({"mode": "free", "grasp": pair.to_json()}))
    assert drawer.load_grasp(path) == (drawer.MODES["free"], pair)
    two = pair.to_json()
    del two["by_height"]["low"], two["by_height"]["high"]["dx"]
    path.write_text(json.dumps({"mode": "free", "grasp": two}))
    with pytest.raises(ValueError, match="pair.json: not a grasp .*missing low"):
        drawer.load_grasp(path)
    two["by_height"]["low"] = two["by_height"]["high"]
    path.write_text(json.dumps({"mode": "free", "grasp": two}))
    with pytest.raises(ValueError, match=r"not a grasp of tune-grasp \(missing dx\)"):
        drawer.load_grasp(path)
    with pytest.raises(ValueError, match="two free grasps and a height"):
        drawer.ByHeight(low, tuned, 0.0)
    out = tmp_path / "low.json"
    assert main(["tune-grasp", "--mode", "free", "--felt-below", "1", "--candidates", "2",
                 "--trials", "2", "--confirm", "1", "--workers", "1", "--out", str(out),
                 "--json"]) == 0  # every object lies below 1 m
    result = json.loads(out.read_text())
    _, chosen = drawer.load_grasp(out)
    assert chosen == drawer.ByHeight(drawer.FreeGrasp(**result["best"]), tuned, 1.0)
    assert main(["tune-grasp", "--mode", "free", "--felt-below", "0.001", "--candidates", "1",
                 "--trials", "1", "--confirm", "1", "--workers", "1"]) == 2
    assert main(["tune-grasp", "--mode", "clamped", "--felt-below", "0.03"]) == 2
