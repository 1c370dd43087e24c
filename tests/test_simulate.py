"""Episodes: every object is touched, the fast path equals the reference, images are right."""

import mujoco
import numpy as np
import pytest

from darkdrawer.objects import load_object_set
from darkdrawer.sim import render, routine, scene, simulate

OBJECTS = load_object_set("default")


@pytest.fixture(scope="module")
def one_episode_each():
    """One 500-step episode per default object, in a seeded random z-pose."""
    rng = np.random.default_rng(0)
    return {
        obj.name: simulate.run_episodes(obj, scene.random_poses(rng, 1), nthread=2)
        for obj in OBJECTS.objects
    }


@pytest.mark.rounding
def test_every_object_compiles_and_is_touched_on_several_sensors(one_episode_each):
    for name, ep in one_episode_each.items():
        assert ep.touch.shape == (1, routine.DEFAULT_STEPS, 19)
        assert np.isfinite(ep.touch).all()
        touched = (ep.touch[0] > 0.01).any(axis=0).sum()
        # measured on these episodes: 7 (bottle, vase, egg) to 15 (cup) of the 19 sensors
        assert touched >= 6, f"{name}: only {touched} sensors touched"


def test_rollout_equals_python_loop():
    obj = OBJECTS["mug"]
    model = scene.build_model(obj)
    poses = scene.random_poses(np.random.default_rng(1), 3)
    controls = routine.controls(200)
    fast = simulate.touch_rollout(model, poses, controls, nthread=2)
    slow = simulate.touch_loop(model, poses, controls)
    assert fast.any()
    np.testing.assert_array_equal(fast, slow)


def test_same_seed_same_arrays_any_thread_count():
    obj = OBJECTS["teapot"]
    a = simulate.run_episodes(obj, scene.random_poses(np.random.default_rng(7), 4), 150, 1)
    b = simulate.run_episodes(obj, scene.random_poses(np.random.default_rng(7), 4), 150, 2)
    np.testing.assert_array_equal(a.touch, b.touch)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.pose, b.pose)
    c = simulate.run_episodes(obj, scene.random_poses(np.random.default_rng(8), 4), 150, 2)
    assert not np.array_equal(a.touch, c.touch)


def test_poses():
    rng = np.random.default_rng(0)
    z = scene.random_poses(rng, 100, "z")
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0)
    assert np.abs(z[:, 1:3]).max() == 0.0
    full = scene.random_poses(rng, 100, "full")
    np.testing.assert_allclose(np.linalg.norm(full, axis=1), 1.0)
    assert np.abs(full[:, 1:3]).max() > 0.1
    with pytest.raises(ValueError, match="rotation"):
        scene.random_poses(rng, 1, "xy")


def test_image_is_non_blank_centred_and_hand_free(one_episode_each):
    for name, ep in one_episode_each.items():
        img = ep.image[0]
        assert img.shape == (64, 64) and img.dtype == np.uint8
        mask = img > 0
        # measured on these images: the object covers 0.07 (egg) to 0.38 (mug) of the image, its
        # centroid within 1.7 px of the centre across and 4.8 px (wine_glass) up and down
        assert 0.05 < mask.mean() < 0.5, f"{name}: object covers {mask.mean():.2f} of the image"
        rows, cols = np.nonzero(mask)
        assert abs(cols.mean() - 31.5) < 3 and abs(rows.mean() - 31.5) < 7, name
    # hand-free: the image equals the image of the object rendered with no hand at all
    obj = OBJECTS["mug"]
    pose = scene.z_rotation(0.4)
    spec = scene.new_spec()
    body = spec.worldbody.add_body(name="object")
    body.add_joint(name="object_ball", type=mujoco.mjtJoint.mjJNT_BALL)
    scene.add_object_geoms(spec, body, obj, "object")
    scene.add_cameras_and_floor(spec)
    alone = spec.compile()
    with render.ObjectImager(alone) as a, render.ObjectImager(scene.build_model(obj)) as b:
        np.testing.assert_array_equal(a.image(pose), b.image(pose))


def test_batches_submitted_back_to_back_equal_each_run_alone():
    controls = routine.controls(120)
    models = [scene.build_model(OBJECTS[name]) for name in ("mug", "teapot", "mug")]
    poses = [scene.random_poses(np.random.default_rng(k), 3) for k in range(3)]
    with simulate.Rollouts(2) as pool:
        running = [pool.submit(m, p, controls) for m, p in zip(models, poses, strict=True)]
        queued = [future.result() for future in running]
    for (state, touch), model, p in zip(queued, models, poses, strict=True):
        alone_state, alone_touch = simulate.rollout_episodes(model, p, controls, 1)
        np.testing.assert_array_equal(touch, alone_touch)
        np.testing.assert_array_equal(state, alone_state)


def test_object_images_are_the_same_from_any_thread_and_any_call_order():
    from concurrent.futures import ThreadPoolExecutor

    models = [scene.build_model(OBJECTS[n]) for n in ("mug", "egg", "mug")]
    poses = scene.random_poses(np.random.default_rng(4), 2, "full")
    here = [simulate.object_images(m, poses) for m in models]
    with ThreadPoolExecutor(1) as other:
        there = other.submit(lambda: [simulate.object_images(m, poses) for m in models]).result()
    for model, a, b in zip(models, here, there, strict=True):
        with render.ObjectImager(model) as fresh:
            np.testing.assert_array_equal(a, fresh.images(poses))
        np.testing.assert_array_equal(a, b)
