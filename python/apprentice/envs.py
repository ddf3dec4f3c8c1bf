"""Gymnasium classes over the native VecEnv (the library's Lockstep)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from ._apprentice import VecEnv

_SEED_LIMIT = 2**64


def _spaces(core: VecEnv):
    obs = spaces.Box(-np.inf, np.inf, shape=(core.obs_dim,), dtype=np.float64)
    act = spaces.Box(core.action_low, core.action_high, dtype=np.float64)
    return obs, act


class ApprenticeEnv(gymnasium.Env):
    """One environment of an apprentice task (a VecEnv of one, stepped in Rust).

    Observations and actions are float64 vectors. ``info`` holds ``success`` (the task's
    goal holds after this step), ``episode_success`` (the episode counts as a success so
    far), ``step`` (control steps taken) and ``state`` on request (``get_state()``).
    Episodes end by truncation at the task's horizon, or by termination where the task
    defines it. Seeding: ``reset(seed=s)`` resets from the library's seed ``s``; without a
    seed, the next seed is drawn from the generator that the last seed started.
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str, model: str | None = None, threads: int = 1):
        self.core = VecEnv(task, 1, threads, model)
        self.task = task
        self.observation_space, self.action_space = _spaces(self.core)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        library_seed = int(self.np_random.integers(0, _SEED_LIMIT, dtype=np.uint64))
        if seed is not None:
            library_seed = int(seed) % _SEED_LIMIT
        obs = self.core.reset([library_seed])[0]
        return obs, {"step": 0}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(1, self.core.action_dim)
        obs, reward, terminated, truncated, success, episode_success = self.core.step(action)
        info = {
            "success": bool(success[0]),
            "episode_success": bool(episode_success[0]),
            "step": self.core.steps_taken(0),
        }
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def get_state(self) -> np.ndarray:
        """The full state (physics, then the task's reset parameters) for ``Expert.act``."""
        return self.core.get_state(0)


class ApprenticeVectorEnv(VectorEnv):
    """``num_envs`` environments of a task stepped together by the library's Lockstep on
    ``threads`` threads (the caller and ``threads - 1`` Rust workers that spin about 2 ms
    between calls, then park; the GIL released while they step).

    Autoreset is Gymnasium's next-step mode: the step after an episode ends resets that
    environment (its action is ignored; reward 0, not terminated, not truncated). ``infos``
    holds ``success`` and ``episode_success`` arrays (with their ``_`` masks).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        threads: int | None = None,
        model: str | None = None,
        **_ignored,
    ):
        self.core = VecEnv(task, num_envs, threads, model)
        self.task = task
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.core)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, num_envs
        )
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._rng = np.random.default_rng()

    def _next_seeds(self, count: int):
        return [int(s) for s in self._rng.integers(0, _SEED_LIMIT, size=count, dtype=np.uint64)]

    def reset(self, *, seed=None, options=None):
        """Resets every environment: ``seed`` an int (environment k gets seed + k) or a list
        of one seed per environment; without a seed, seeds from the generator."""
        if seed is None:
            seeds = self._next_seeds(self.num_envs)
        elif isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"{len(seed)} seeds for {self.num_envs} environments")
            seeds = [int(s) % _SEED_LIMIT for s in seed]
            self._rng = np.random.default_rng(seeds[0])
        else:
            seeds = [(int(seed) + k) % _SEED_LIMIT for k in range(self.num_envs)]
            self._rng = np.random.default_rng(int(seed))
        obs = self.core.reset(seeds)
        self._needs_reset[:] = False
        return obs, {}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64).reshape(
            self.num_envs, self.core.action_dim
        ).copy()
        resetting = np.flatnonzero(self._needs_reset)
        # Next-step autoreset: the environments whose episode ended are reset now and do
        # not step (their action is ignored); the others step in parallel.
        active = None
        reset_rows = {}
        if resetting.size:
            seeds = self._next_seeds(resetting.size)
            for k, s in zip(resetting, seeds):
                reset_rows[int(k)] = self.core.reset_one(int(k), s)
            active = [not r for r in self._needs_reset]
        obs, reward, terminated, truncated, success, episode_success = self.core.step(
            actions, active
        )
        for k, row in reset_rows.items():
            obs[k] = row
        self._needs_reset = terminated | truncated
        infos = {
            "success": success,
            "_success": np.ones(self.num_envs, dtype=bool),
            "episode_success": episode_success,
            "_episode_success": np.ones(self.num_envs, dtype=bool),
        }
        return obs, reward, terminated, truncated, infos

    def get_state(self, index: int) -> np.ndarray:
        """The full state of environment ``index`` (for ``Expert.act``)."""
        return self.core.get_state(index)


def make(task: str, **kwargs) -> ApprenticeEnv:
    """One environment of ``task`` (see ``apprentice.tasks()``)."""
    return ApprenticeEnv(task, **kwargs)


def make_vec(task: str, num_envs: int, threads: int | None = None, **kwargs) -> ApprenticeVectorEnv:
    """``num_envs`` environments of ``task`` on ``threads`` Rust threads (default: one per
    environment up to the cores)."""
    return ApprenticeVectorEnv(task, num_envs, threads, **kwargs)
