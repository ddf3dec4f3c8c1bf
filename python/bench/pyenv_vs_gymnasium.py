#!/usr/bin/env python3
"""`bench py`: our vectorized ADROIT environment driven from Python against gymnasium-robotics,
in the same process, interleaved.

usage: pyenv_vs_gymnasium.py [TASK=relocate] [--steps 2000] [--rounds 5] [--num-envs 8]
                             [--threads 2]

Ours: apprentice.make_vec(TASK, num_envs, threads) (2 worker threads, each stepping
num_envs / threads environments per call) with random actions (a uniform
draw per step, as gymnasium's action_space.sample()), next-step autoreset included. Theirs:
gymnasium-robotics AdroitHand<Task>-v1, one environment in this process (its fastest
configuration on this machine; its AsyncVectorEnv over 2 processes is slower), env.reset()
when an episode ends. Both count environment steps per second (one step = 5 physics steps).
Rounds alternate ours / theirs; the ratio printed is the median of the per-round ratios.

prints: pyenv_steps_per_s, gymnasium_steps_per_s, and last pyenv_vs_gymnasium
"""
import argparse
import statistics
import time
import warnings

import gymnasium as gym
import numpy as np

import apprentice

warnings.filterwarnings("ignore")


def ours(envs, steps, rng):
    low, high = envs.single_action_space.low, envs.single_action_space.high
    n = envs.num_envs
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.uniform(low, high, size=(n, low.size)))
    return steps * n / (time.perf_counter() - t0)


def theirs(env, steps):
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(env.action_space.sample())
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("task", nargs="?", default="relocate")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(f"AdroitHand{a.task.capitalize()}-v1")
    env.reset(seed=0)
    env.action_space.seed(0)
    envs = apprentice.make_vec(a.task, a.num_envs, threads=a.threads)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    ours(envs, 50, rng)
    theirs(env, 50)
    mine, gyms, ratios = [], [], []
    for _ in range(a.rounds):
        m = ours(envs, max(1, a.steps // a.num_envs), rng)
        g = theirs(env, a.steps)
        mine.append(m)
        gyms.append(g)
        ratios.append(m / g)
    print(f"engine: apprentice MuJoCo {apprentice.mujoco_version()}, gymnasium-robotics "
          f"MuJoCo {__import__('mujoco').__version__}")
    print(f"pyenv_steps_per_s: {statistics.median(mine):.0f} ({a.num_envs} envs, {a.threads} threads)")
    print(f"gymnasium_steps_per_s: {statistics.median(gyms):.0f} (1 env)")
    print(f"pyenv_vs_gymnasium: {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
