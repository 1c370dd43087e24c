"""The exploration scene: the hand above one object that is fixed in place but free to rotate."""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer.lru import LruCache
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import hand

TIMESTEP = 0.01  # s, one control step = one physics step
OBJECT_POS = (0.0, 0.0, 0.0)  # m, the object's centre (its ball joint)
OBJECT_JOINT = "object_ball"  # the object's ball joint; its qpos is the pose (w, x, y, z)
OBJECT_BODY = "object"  # the body that carries the object's parts
OBJECT_DAMPING = 0.3  # N m s / rad, rotational damping of the ball joint
OBJECT_FRICTIONLOSS = 0.03  # N m, dry friction of the ball joint
OBJECT_DENSITY = 400.0  # kg / m^3, light household objects
OBJECT_ARMATURE = 2e-5  # kg m^2, keeps small objects stable on their ball joint
FRICTION = (0.9, 0.01, 0.0001)  # sliding, torsional, rolling
PALM_BOTTOM_HEIGHT = 0.075  # m, palm surface above the object centre at home
# The hand's home puts this palm-frame point (m) right above the object centre.
PALM_TARGET = (-0.020, -0.052)
OBJECT_GEOM_GROUP = 2
FLOOR_GROUP = 3
OBJECT_RGBA = (0.82, 0.55, 0.30, 1.0)
IMAGE_CAMERA = "object_cam"
SCENE_CAMERA = "scene_cam"
IMAGE_CAMERA_DISTANCE = 0.34  # m
IMAGE_CAMERA_ELEVATION = 30.0  # deg above the horizon
IMAGE_FOVY = 26.0  # deg: a 12 cm object fills most of the frame


@dataclass(frozen=True)
class SceneConfig:
    """Physics options of the exploration scene."""

    timestep: float = TIMESTEP  # s
    object_damping: float = OBJECT_DAMPING  # N m s / rad
    object_frictionloss: float = OBJECT_FRICTIONLOSS  # N m
    gravity: bool = True


def hand_home() -> tuple[float, float, float]:
    """World position (m) of the hand mount at home: the palm centred above the object."""
    palm_y = -sum(hand.WRIST_CHAIN)
    return (
        OBJECT_POS[0] - PALM_TARGET[0],
        OBJECT_POS[1] - palm_y - PALM_TARGET[1],
        OBJECT_POS[2] + PALM_BOTTOM_HEIGHT + hand.PALM_HALF[2],
    )


def new_spec(cfg: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """An empty spec with the project's units (radians) and fast physics and visual settings."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.iterations = 20
    spec.option.ls_iterations = 8
    if not cfg.gravity:
        spec.option.gravity = [0, 0, 0]
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.map.znear = 0.01
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    return spec


def add_object_geoms(spec: mujoco.MjSpec, body, obj: ObjectModel, prefix: str,
                     rgba=OBJECT_RGBA) -> None:
    """Add each convex part of ``obj`` as a mesh geom on ``body`` (meshes named prefix_i)."""
    for i, part in enumerate(obj.parts):
        mesh = f"{prefix}_{i}"
        spec.add_mesh(
            name=mesh,
            uservert=np.asarray(part.vertices, np.float64).ravel().tolist(),
            userface=np.asarray(part.faces, np.int32).ravel().tolist(),
        )
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, density=OBJECT_DENSITY,
            rgba=list(rgba), friction=list(FRICTION), group=OBJECT_GEOM_GROUP,
            contype=hand.WORLD_CONTYPE, conaffinity=hand.WORLD_CONAFFINITY,
        )


def add_cameras_and_floor(spec: mujoco.MjSpec) -> None:
    """Add the object-image camera, the figure camera, a light and a floor far below."""
    el = np.deg2rad(IMAGE_CAMERA_ELEVATION)
    eye = np.array(OBJECT_POS) + IMAGE_CAMERA_DISTANCE * np.array(
        [0.0, -np.cos(el), np.sin(el)]
    )
    spec.worldbody.add_camera(
        name=IMAGE_CAMERA, pos=eye.tolist(), xyaxes=[1, 0, 0, 0, np.sin(el), np.cos(el)],
        fovy=IMAGE_FOVY,
    )
    spec.worldbody.add_camera(
        name=SCENE_CAMERA, pos=[0.27, -0.25, 0.17], fovy=45.0,
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY, targetbody=OBJECT_BODY,
    )
    spec.worldbody.add_light(pos=[0.3, -0.3, 0.8], dir=[-0.3, 0.3, -0.8], diffuse=[0.5] * 3)
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, -0.16], size=[0.5, 0.5, 0.01],
        rgba=[0.92, 0.92, 0.9, 1], contype=0, conaffinity=0, group=FLOOR_GROUP,
    )


def build_spec(obj: ObjectModel, cfg: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """The exploration scene for one object: hand at home, object on a damped ball joint."""
    spec = new_spec(cfg)
    spec.modelname = f"darkdrawer_{obj.name}"
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=list(OBJECT_POS))
    body.add_joint(
        name=OBJECT_JOINT, type=mujoco.mjtJoint.mjJNT_BALL, damping=cfg.object_damping,
        frictionloss=cfg.object_frictionloss, armature=OBJECT_ARMATURE,
    )
    add_object_geoms(spec, body, obj, prefix="object")
    add_cameras_and_floor(spec)
    hand.add_hand(spec, hand_home())
    return spec


# Compiled scenes kept, least recently used dropped first. A model is about 0.2 MB and compiles
# in a few ms; 64 covers the default set (25) and an env's object pool, while a pass over a
# large procedural set (datasets visit objects in order) no longer keeps every model alive.
MODEL_CACHE_SIZE = 64
_MODELS: LruCache[mujoco.MjModel] = LruCache(MODEL_CACHE_SIZE)


def build_model(obj: ObjectModel, cfg: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """Compiled exploration scene for ``obj`` (LRU-cached per object geometry and config)."""
    return _MODELS.get((object_key(obj), cfg), lambda: build_spec(obj, cfg).compile())


@functools.lru_cache(maxsize=4 * MODEL_CACHE_SIZE)  # an object is hashed by its parts' identity
def object_key(obj: ObjectModel) -> str:
    """Content hash of one object's geometry: 16 hex digits."""
    h = hashlib.sha256(obj.name.encode())
    for part in obj.parts:
        h.update(np.round(np.asarray(part.vertices, np.float64), 7).tobytes())
        h.update(np.asarray(part.faces, np.int32).tobytes())
    return h.hexdigest()[:16]


def z_rotation(angle: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle`` (rad) about z: (4,)."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def random_poses(rng: np.random.Generator, n: int, rotation: str = "z") -> np.ndarray:
    """``n`` random object poses as unit quaternions (w, x, y, z): (n, 4).

    ``"z"``: uniform rotation about the vertical (the paper); ``"full"``: uniform on SO(3).
    """
    if rotation == "z":
        return np.stack([z_rotation(a) for a in rng.uniform(0.0, 2 * np.pi, n)]) if n else \
            np.zeros((0, 4))
    if rotation == "full":
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)
    raise ValueError(f"rotation must be 'z' or 'full', got {rotation!r}")


def unstable(data: mujoco.MjData) -> bool:
    """Whether MuJoCo has flagged a bad acceleration (and reset the simulation) in ``data``."""
    return data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0


def initial_state(model: mujoco.MjModel, pose: np.ndarray) -> mujoco.MjData:
    """MjData at the start of an episode: hand at home, object in ``pose`` (4,), at rest."""
    data = mujoco.MjData(model)
    data.joint(OBJECT_JOINT).qpos[:] = pose
    mujoco.mj_forward(model, data)
    return data
