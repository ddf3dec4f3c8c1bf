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
Rounds alternate ours / theirs / the raw engine; the ratio printed is the median of the per-round
ratios.

The raw engine: the peer's model and data stepped by the peer's engine with nothing else
(mujoco.mj_step(model, data, nstep=frame_skip) on random controls, no observation, reward or
Python environment), in `threads` processes at once. Its rate over the peer's is the most any
environment that runs the peer's engine on `threads` cores can reach against it: the ratio's
bound on this machine, printed as `raw_bound_vs_gymnasium` (on MuJoCo 4.0.1 ours runs the same
engine; on 2.2.2 ours runs a slower one).

prints: pyenv_steps_per_s, gymnasium_steps_per_s, raw_engine_steps_per_s,
raw_bound_vs_gymnasium, and last pyenv_vs_gymnasium
"""
import argparse
import multiprocessing as mp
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


def raw_worker(task, seed, jobs, out):
    """One process stepping the peer's engine alone on the peer's model; puts its rate."""
    import gymnasium_robotics
    import mujoco

    warnings.filterwarnings("ignore")
    gym.register_envs(gymnasium_robotics)
    u = gym.make(f"AdroitHand{task.capitalize()}-v1").unwrapped
    u.reset(seed=seed)
    m, d, k = u.model, u.data, u.frame_skip
    rng = np.random.default_rng(seed)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    ctrls = rng.uniform(lo, hi, size=(200, m.nu))
    for i in range(50):
        d.ctrl[:] = ctrls[i]
        mujoco.mj_step(m, d, nstep=k)
    while True:
        steps = jobs.get()
        if steps is None:
            return
        u.reset(seed=seed)
        t0 = time.perf_counter()
        for i in range(steps):
            if i % 200 == 0 and i:
                u.reset(seed=seed + i)
            d.ctrl[:] = ctrls[i % 200]
            mujoco.mj_step(m, d, nstep=k)
        out.put(steps / (time.perf_counter() - t0))


def raw(pool, steps):
    """The raw engine's env steps per second summed over the processes, all started together."""
    jobs, out = pool
    for q in jobs:
        q.put(max(1, steps // len(jobs)))
    return sum(out.get() for _ in jobs)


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
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    jobs = [ctx.Queue() for _ in range(a.threads)]
    procs = [
        ctx.Process(target=raw_worker, args=(a.task, 1000 * i, q, out))
        for i, q in enumerate(jobs)
    ]
    for p in procs:
        p.start()
    ours(envs, 50, rng)
    theirs(env, 50)
    raw((jobs, out), 50)
    mine, gyms, raws, ratios, bounds = [], [], [], [], []
    for _ in range(a.rounds):
        m = ours(envs, max(1, a.steps // a.num_envs), rng)
        g = theirs(env, a.steps)
        r = raw((jobs, out), a.steps)
        mine.append(m)
        gyms.append(g)
        raws.append(r)
        ratios.append(m / g)
        bounds.append(r / g)
    for q in jobs:
        q.put(None)
    for p in procs:
        p.join()
    print(f"engine: apprentice MuJoCo {apprentice.mujoco_version()}, gymnasium-robotics "
          f"MuJoCo {__import__('mujoco').__version__}")
    print(f"pyenv_steps_per_s: {statistics.median(mine):.0f} ({a.num_envs} envs, {a.threads} threads)")
    print(f"gymnasium_steps_per_s: {statistics.median(gyms):.0f} (1 env)")
    print(f"raw_engine_steps_per_s: {statistics.median(raws):.0f} ({a.threads} processes, "
          f"the peer's engine and model alone)")
    print(f"raw_bound_vs_gymnasium: {statistics.median(bounds):.2f}")
    print(f"pyenv_vs_gymnasium: {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
