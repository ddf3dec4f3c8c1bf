"""The Python package: shapes and dtypes, seeding, Gymnasium's checker, the same numbers as
the Rust binaries, experts as label functions, the readers."""

import os
import pathlib
import subprocess

import gymnasium
import numpy as np
import pytest

import apprentice

ROOT = pathlib.Path(__file__).resolve().parents[2]
# The Rust binaries, built like the package (release: a debug build's physics differs from a
# release build's in the last bits): $APPRENTICE_BIN_DIR or target/release.
BIN = pathlib.Path(os.environ.get("APPRENTICE_BIN_DIR", ROOT / "target" / "release"))

ALL = apprentice.tasks()
ADROIT = ["relocate", "door", "hammer", "pen"]


def binary(name):
    path = BIN / name
    if not path.exists():
        pytest.skip(f"{path} not built (cargo build --release --bin {name})")
    return str(path)


def pendulum(*args, out):
    """Runs the release `pendulum` binary with `args` and `--out out`."""
    subprocess.run(
        [binary("pendulum"), *args, "--out", str(out)], check=True, capture_output=True
    )


@pytest.mark.parametrize("task", ALL)
def test_reset_and_step_shapes_and_dtypes(task):
    env = apprentice.make(task)
    obs, info = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float64
    assert env.observation_space.contains(obs)
    action = env.action_space.sample()
    obs, reward, terminated, truncated, info = env.step(action)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float64
    assert isinstance(reward, float) and np.isfinite(reward)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert info["step"] == 1 and isinstance(info["success"], bool)
    state = env.get_state()
    assert state.shape == (env.core.state_dim,) and state.dtype == np.float64


@pytest.mark.parametrize("task", ALL)
def test_gymnasium_env_checker_passes(task):
    from gymnasium.utils.env_checker import check_env

    check_env(gymnasium.make(f"apprentice/{task.capitalize()}-v0").unwrapped, skip_render_check=True)


def test_seeding_is_deterministic_and_seeds_differ():
    def rollout(seed):
        env = apprentice.make("peg2d")
        obs = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(5)
        for _ in range(20):
            obs.append(env.step(rng.uniform(-1, 1, 3))[0])
        return np.array(obs)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_vector_env_matches_single_envs_and_autoresets():
    n = 3
    envs = apprentice.make_vec("pendulum", n, threads=2)
    assert envs.observation_space.shape == (n, 2) and envs.action_space.shape == (n, 1)
    obs, _ = envs.reset(seed=[11, 12, 13])
    singles = [apprentice.make("pendulum") for _ in range(n)]
    single_obs = [s.reset(seed=11 + k)[0] for k, s in enumerate(singles)]
    assert np.array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(0)
    horizon = envs.core.horizon
    for t in range(horizon):
        actions = rng.uniform(-2, 2, (n, 1))
        obs, reward, terminated, truncated, infos = envs.step(actions)
        for k, s in enumerate(singles):
            o, r, te, tr, _ = s.step(actions[k])
            assert np.array_equal(obs[k], o) and reward[k] == r
        assert obs.dtype == np.float64 and infos["success"].shape == (n,)
    assert truncated.all(), "every episode ends at the horizon"
    # Next-step autoreset: this step resets every environment and ignores the actions.
    obs, reward, terminated, truncated, _ = envs.step(np.zeros((n, 1)))
    assert (reward == 0).all() and not terminated.any() and not truncated.any()
    assert envs.core.steps_taken(0) == 0


def test_bad_input_is_a_value_error_naming_it():
    with pytest.raises(ValueError, match="unknown task"):
        apprentice.make("humanoid")
    env = apprentice.make_vec("pendulum", 2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.core.step(np.zeros((3, 1)))
    with pytest.raises(ValueError):
        env.core.step(np.full((2, 1), np.nan))
    with pytest.raises(ValueError, match="num_envs"):
        apprentice.VecEnv("pendulum", 0)


def test_the_same_numbers_as_rust_and_the_expert_labels_its_demonstrations(tmp_path):
    """`pendulum demos` (Rust) against the Python environment reset with the same episode
    seed and stepped with the recorded actions; the Python expert's labels at the replayed
    states are the recorded actions."""
    out = tmp_path / "demos"
    pendulum("demos", "--expert", "tvlg", "--episodes", "1", out=out)
    data = apprentice.load_dataset(str(out / "demos.npz"))
    with np.load(out / "demos.npz") as raw:
        for key in ["observations", "actions", "rewards", "initial_states"]:
            assert np.array_equal(data[key], raw[key].reshape(data[key].shape)), key
    assert data["metadata"]["task"] == "pendulum"
    env = apprentice.make("pendulum")
    obs, _ = env.reset(seed=apprentice.episode_seed(0, 0))
    assert np.array_equal(env.get_state(), data["initial_states"][0])
    expert = apprentice.Expert("pendulum", "tvlg")
    length = int(data["episode_lengths"][0])
    for t in range(length):
        assert np.array_equal(obs, data["observations"][t]), f"observation {t}"
        label = expert.act(env.get_state(), t)
        assert np.allclose(label, data["actions"][t], rtol=0, atol=1e-12), f"label {t}"
        obs, reward, *_ = env.step(data["actions"][t])
        assert reward == data["rewards"][t], f"reward {t}"


def test_a_checkpoint_acts_and_a_garbage_one_is_refused(tmp_path):
    out = tmp_path / "npg"
    pendulum("npg", "--pg-iterations", "1", "--trajectories", "4", "--eval-episodes", "1", out=out)
    policy = apprentice.Policy(str(out / "policy.safetensors"))
    assert (policy.obs_dim, policy.act_dim, policy.task) == (2, 1, "pendulum")
    action = policy.act(np.array([0.1, -0.2]))
    assert action.shape == (1,) and action.dtype == np.float64 and np.isfinite(action).all()
    with pytest.raises(ValueError, match="obs"):
        policy.act(np.zeros(3))
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\xff" * 100)
    with pytest.raises(ValueError):
        apprentice.Policy(str(bad))


def test_reach_has_no_expert():
    with pytest.raises(ValueError, match="no expert"):
        apprentice.Expert("reach")


def test_adroit_expert_labels_a_state():
    env = apprentice.make("relocate")
    env.reset(seed=0)
    expert = apprentice.Expert("relocate")
    assert expert.kind == "sampling"
    action = expert.act(env.get_state(), 0)
    assert action.shape == env.action_space.shape and np.isfinite(action).all()
    with pytest.raises(ValueError, match="sampling"):
        apprentice.Expert("relocate", "tvlg")


def test_stable_baselines3_ppo_trains_a_few_thousand_steps():
    sb3 = pytest.importorskip("stable_baselines3")
    env = apprentice.make("pendulum")
    model = sb3.PPO("MlpPolicy", env, n_steps=512, batch_size=64, seed=0, verbose=0)
    model.learn(total_timesteps=2048)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float64))


def test_the_mpc_expert_labels_its_demonstrations(tmp_path):
    """`pendulum demos --expert mpc` (Rust) against the Python MPC expert at the replayed
    states, labelled in order."""
    out = tmp_path / "demos"
    pendulum("demos", "--expert", "mpc", "--episodes", "1", out=out)
    data = apprentice.load_dataset(str(out / "demos.npz"))
    env = apprentice.make("pendulum")
    env.reset(seed=apprentice.episode_seed(0, 0))
    expert = apprentice.Expert("pendulum", "mpc")
    assert expert.kind == "mpc"
    for t in range(40):
        label = expert.act(env.get_state(), t)
        assert np.allclose(label, data["actions"][t], rtol=0, atol=1e-9), f"label {t}"
        env.step(data["actions"][t])
    with pytest.raises(ValueError, match="tvlg"):
        apprentice.Expert("pendulum", "sampling")
