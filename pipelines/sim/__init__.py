"""The built-in longitudinal driving simulator (radar + DBSCAN, drowsiness-delayed actions).

Importing this package registers ``drowsy/LongitudinalBraking-v0`` with Gymnasium:
``gymnasium.make("pipelines.sim:drowsy/LongitudinalBraking-v0")`` works in a fresh
interpreter (Gymnasium imports the module named before the colon).
"""

import gymnasium

from .core import ACTION_NAMES, ACTIONS, BatchedSimulator, make_episode  # noqa: F401
from .env import LongitudinalBrakingEnv, VectorLongitudinalEnv  # noqa: F401

ENV_ID = "drowsy/LongitudinalBraking-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="pipelines.sim.env:LongitudinalBrakingEnv")
