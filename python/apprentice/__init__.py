"""apprentice from Python.

Every task of the Rust library (pendulum, cartpole, peg2d, peg3d, swimmer, walker, octopus,
reach and the ADROIT hand: relocate, door, hammer, pen) as a Gymnasium environment and as a
Gymnasium vector environment stepped by the library's Lockstep on its own threads with the GIL
released; the experts as label functions; readers of the library's datasets and checkpoints.

    import apprentice
    env = apprentice.make("relocate")              # gymnasium.Env
    envs = apprentice.make_vec("relocate", 8)      # gymnasium.vector.VectorEnv, 8 copies
    expert = apprentice.Expert("relocate")         # expert.act(state, step) -> action
    data = apprentice.load_dataset("demos.npz")    # dict of numpy arrays
    policy = apprentice.Policy("policy.safetensors")

The environments are also registered with Gymnasium as ``apprentice/<Task>-v0`` (e.g.
``gymnasium.make("apprentice/Relocate-v0")``).
"""

from ._apprentice import (
    Expert,
    Policy,
    VecEnv,
    episode_seed,
    load_dataset,
    mujoco_version,
    tasks,
)
from .envs import ApprenticeEnv, ApprenticeVectorEnv, make, make_vec

__all__ = [
    "ApprenticeEnv",
    "ApprenticeVectorEnv",
    "Expert",
    "Policy",
    "VecEnv",
    "episode_seed",
    "load_dataset",
    "make",
    "make_vec",
    "mujoco_version",
    "tasks",
]


def _register():
    import gymnasium

    for name in tasks():
        env_id = f"apprentice/{name.capitalize()}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="apprentice.envs:ApprenticeEnv",
                kwargs={"task": name},
                vector_entry_point="apprentice.envs:ApprenticeVectorEnv",
            )


_register()
