"""quadgain: hybrid MPC + adaptive-PID + SMDOB quadrotor control as a Gymnasium environment.

Importing the package registers the environments (Gymnasium 1.x has no plugin entry points;
``gymnasium.make("quadgain:quadgain/Track-v0")`` imports it for you):

* ``quadgain/Track-v0``: track a reference path (default: EuRoC V1_02_medium);
* ``quadgain/Step-v0``: a position step (rise and settling);
* ``quadgain/UrbanCanyon-v0``: a 16 m/s rooftop wind channelled along a street, with wakes,
  side-street jets and the canyon vortex, between geofence walls (issue 20; docs/MODEL.md).

A trained regulator runs without torch: :func:`quadgain.load_regulator` loads an export of
``training/export.py`` into the Rust forward pass (``regulator(obs) -> alpha``).

Each id has a ``vector_entry_point`` (one Rust batch for N envs); see
:class:`quadgain.env.QuadgainEnv` for spaces, reward and episode end.
"""

from gymnasium.envs.registration import register, registry

from quadgain._core import FEATURE_CLIP, FEATURE_NAMES, SCENARIOS, __version__
from quadgain.exceptions import (
    ConfigError,
    EnvIndexError,
    EpisodeFinishedError,
    InvalidActionError,
    NoAsyncCallError,
    OutputError,
    QuadgainError,
    RegulatorError,
    ResetNeededError,
    ScenarioError,
    SnapshotError,
)
from quadgain.regulator import RustRegulator, load_regulator

__all__ = [
    "FEATURE_CLIP",
    "FEATURE_NAMES",
    "SCENARIOS",
    "ConfigError",
    "EnvIndexError",
    "EpisodeFinishedError",
    "InvalidActionError",
    "NoAsyncCallError",
    "OutputError",
    "QuadgainError",
    "RegulatorError",
    "ResetNeededError",
    "RustRegulator",
    "ScenarioError",
    "SnapshotError",
    "__version__",
    "load_regulator",
]

# Quadrotor
# ----------------------------------------
_ENVS = {
    # id: (kwargs, max_episode_steps at 20 steps/s)
    "quadgain/Track-v0": ({"scenario": "V1_02_medium"}, 4000),
    "quadgain/Step-v0": ({"scenario": "step"}, 400),
    "quadgain/UrbanCanyon-v0": ({"scenario": "urban_canyon"}, 2000),
}

for _id, (_kwargs, _steps) in _ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="quadgain.env:QuadgainEnv",
            vector_entry_point="quadgain.vector:QuadgainVectorEnv",
            max_episode_steps=_steps,
            kwargs=_kwargs,
        )
