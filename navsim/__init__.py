"""The house world: procedural rooms on PyBullet and the ObjectNav Gymnasium env.

``navsim.ObjectNavEnv`` or ``gymnasium.make("navsim/ObjectNav-v0", split=..., ...)``.
"""

from gymnasium.envs.registration import register, registry

from navsim.cache import identity as cache_identity
from navsim.catalog import CATEGORIES, ROOM_TYPES, SPLITS, TARGETS
from navsim.env import NavConfig, ObjectNavEnv
from navsim.generator import generate_scene

ENV_ID = "navsim/ObjectNav-v0"
if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="navsim.env:ObjectNavEnv")

__all__ = [
    "CATEGORIES",
    "ENV_ID",
    "NavConfig",
    "ObjectNavEnv",
    "ROOM_TYPES",
    "SPLITS",
    "TARGETS",
    "cache_identity",
    "generate_scene",
]
