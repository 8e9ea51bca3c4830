"""PPO and SAC with the Table-2 GainTransformer as actor: policy structure, YAML, tiny runs.

Each run (a few hundred PPO or SAC steps on the perturbed/windy training distribution) is
trained once per module; its export is reloaded in the Rust forward pass
(``quadgain.load_regulator``), compared with the PyTorch policy's deterministic action, and
flown in the env and the CLI.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest
import torch
from gymnasium import spaces

from training.export import export, load
from training.model import GainTransformer, ModelConfig
from training.rl.algos import ALGOS, load_actor, make_model
from training.rl.hyperparams import (
    DEFAULT_HYPERPARAMS,
    DEFAULT_SAC_HYPERPARAMS,
    algo_kwargs,
    default_hyperparams,
    env_kwargs_for,
    load_hyperparams,
    parse_override,
)
from training.rl.policies import GainTransformerPolicy, GainTransformerSACPolicy
from training.rl.train import make_venv, train

ROOT = pathlib.Path(__file__).resolve().parent.parent

ENV_ID = "quadgain/Track-v0"
#: The documented PyTorch-vs-Rust parity bound on alpha (training/README.md).
PARITY_TOL = 1e-5
#: A tiny budget: 2 envs x 64 steps per rollout, 256 steps, episodes of 48 steps (2.4 s).
TINY = [
    "n_envs:2",
    "n_timesteps:256",
    "n_steps:64",
    "batch_size:64",
    "n_epochs:1",
    "eval_freq:128",
    "n_eval_episodes:2",
    "checkpoint_freq:128",
    "env_kwargs:{max_episode_steps: 48}",  # ppo.yml's training split of the distribution
]
#: The same budget for SAC: 64 warm-up steps, then one batch-32 update per vec-env step.
TINY_SAC = [
    "n_envs:2",
    "n_timesteps:256",
    "learning_starts:64",
    "batch_size:32",
    "buffer_size:1024",
    "train_freq:1",
    "gradient_steps:1",
    "eval_freq:128",
    "n_eval_episodes:2",
    "checkpoint_freq:128",
    "env_kwargs:{max_episode_steps: 48}",
]
TINY_BY_ALGO = {"ppo": TINY, "sac": TINY_SAC}


def _hp(algo: str) -> dict:
    return load_hyperparams(
        default_hyperparams(algo), ENV_ID, parse_override(TINY_BY_ALGO[algo]), algo
    )


def _spaces(window: int = 16) -> tuple[spaces.Box, spaces.Box]:
    return (
        spaces.Box(-5.0, 5.0, (window, 20), np.float32),
        spaces.Box(-1.0, 1.0, (12,), np.float32),
    )


def test_yaml_parses_into_valid_kwargs() -> None:
    """The shipped YAML gives PPO kwargs, policy kwargs and env kwargs that construct."""
    from quadgain.sb3 import QuadgainVecEnv
    from stable_baselines3 import PPO

    hp = load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID)
    # the dotted path RL Zoo imports (tests/test_rl_zoo.py), naming this policy
    assert hp["policy"] == ALGOS["ppo"].policy_path == "training.rl.policies.GainTransformerPolicy"
    assert int(float(hp["n_timesteps"])) > 0 and int(hp["n_envs"]) > 0
    env_kw = env_kwargs_for(ENV_ID, hp)
    # the training split of the distribution; the held-out env flies the validation split
    assert env_kw["distribution"] == "train" and "scenario" not in env_kw and "scenarios" not in env_kw
    assert hp["eval_env_kwargs"] == {"distribution": "validation"}
    kw = algo_kwargs(hp, "ppo")
    venv = QuadgainVecEnv(num_envs=2, seed=0, num_threads=1, **env_kw)
    model = PPO(GainTransformerPolicy, venv, device="cpu", seed=0, **kw)
    assert model.n_steps == hp["n_steps"] and model.batch_size == hp["batch_size"]
    assert isinstance(model.policy.gain_transformer, GainTransformer)


def test_yaml_errors_are_named(tmp_path: pathlib.Path) -> None:
    """Unknown keys, a missing id and malformed overrides raise ValueError naming them."""
    with pytest.raises(ValueError, match="no entry for env id"):
        load_hyperparams(DEFAULT_HYPERPARAMS, "quadgain/Nope-v0")
    with pytest.raises(ValueError, match="unknown keys.*'n_stepz'"):
        load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID, {"n_stepz": 3})
    with pytest.raises(ValueError, match="key:value"):
        parse_override(["n_steps=3"])
    assert parse_override(["learning_rate:lin_3e-4", "n_envs:4"]) == {
        "learning_rate": "lin_3e-4",
        "n_envs": 4,
    }
    # the env id's entry stays a file RL Zoo can read: train_sb3's keys go in their section
    misplaced = tmp_path / "misplaced.yml"
    misplaced.write_text(f"{ENV_ID}:\n  n_timesteps: 64\n  eval_freq: 32\n")
    with pytest.raises(ValueError, match=r"\['eval_freq'\] are quadgain-train-sb3's own keys.*train_sb3:"):
        load_hyperparams(misplaced, ENV_ID)
    foreign = tmp_path / "foreign.yml"
    foreign.write_text(f"{ENV_ID}:\n  n_timesteps: 64\ntrain_sb3:\n  {ENV_ID}:\n    n_steps: 32\n")
    with pytest.raises(ValueError, match=r"\[train_sb3\].*unknown keys \['n_steps'\]"):
        load_hyperparams(foreign, ENV_ID)
    # the bare policy name is accepted beside the dotted path; another policy is not
    assert load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID, {"policy": "GainTransformerPolicy"})
    with pytest.raises(ValueError, match="policy must be GainTransformerPolicy"):
        load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID, {"policy": "MlpPolicy"})


def test_actor_is_the_gain_transformer() -> None:
    """The policy's deterministic action is GainTransformer(obs), from the same module."""
    torch.set_num_threads(1)
    obs_space, act_space = _spaces()
    policy = GainTransformerPolicy(obs_space, act_space, lambda _: 1e-4)
    gt = policy.gain_transformer
    assert isinstance(gt, GainTransformer) and gt.cfg == ModelConfig()
    assert policy.mlp_extractor.policy_net is gt
    assert isinstance(policy.action_net, torch.nn.Identity)
    # every actor parameter is trained by the policy's optimizer, and nothing else is in it twice
    opt_ids = {id(p) for g in policy.optimizer.param_groups for p in g["params"]}
    assert {id(p) for p in gt.parameters()} <= opt_ids
    assert opt_ids == {id(p) for p in policy.parameters()}
    x = torch.randn(7, 16, 20) * 2.0
    with torch.no_grad():
        mean = policy.get_distribution(x).distribution.mean
        assert torch.equal(mean, gt(x))
        assert torch.equal(policy._predict(x, deterministic=True), gt(x))
    # the critic never reads the transformer
    assert not any(
        p is q for p in policy.mlp_extractor.value_net.parameters() for q in gt.parameters()
    )


def test_policy_refuses_a_mismatched_window() -> None:
    """An observation window other than the model's is refused, naming both."""
    obs_space, act_space = _spaces(window=8)
    with pytest.raises(ValueError, match="window=16"):
        GainTransformerPolicy(obs_space, act_space, lambda _: 1e-4)


def test_sac_yaml_parses_into_valid_kwargs() -> None:
    """The shipped SAC YAML gives SAC kwargs and policy kwargs that construct."""
    from quadgain.sb3 import QuadgainVecEnv
    from stable_baselines3 import SAC

    assert default_hyperparams("sac") == DEFAULT_SAC_HYPERPARAMS
    hp = load_hyperparams(DEFAULT_SAC_HYPERPARAMS, ENV_ID, algo="sac")
    assert hp["policy"] == ALGOS["sac"].policy_path == "training.rl.policies.GainTransformerSACPolicy"
    env_kw = env_kwargs_for(ENV_ID, hp)
    # the same training distribution as the PPO entry, so the held-out reports compare
    ppo_env = env_kwargs_for(ENV_ID, load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID))
    assert env_kw == ppo_env
    kw = algo_kwargs(hp, "sac")
    venv = QuadgainVecEnv(num_envs=2, seed=0, num_threads=1, **env_kw)
    model = SAC(GainTransformerSACPolicy, venv, device="cpu", seed=0, **{**kw, "buffer_size": 64})
    assert model.batch_size == hp["batch_size"] and model.gradient_steps == hp["gradient_steps"]
    assert model.target_entropy == -12.0
    assert abs(float(model.log_ent_coef.detach().exp()) - 0.05) < 1e-6
    assert isinstance(model.policy.gain_transformer, GainTransformer)
    # each algorithm refuses the other's keys and policy, naming them
    with pytest.raises(ValueError, match="unknown keys.*'n_epochs'.*sac"):
        load_hyperparams(DEFAULT_SAC_HYPERPARAMS, ENV_ID, {"n_epochs": 3}, algo="sac")
    with pytest.raises(ValueError, match="unknown keys.*'buffer_size'.*ppo"):
        load_hyperparams(DEFAULT_SAC_HYPERPARAMS, ENV_ID, algo="ppo")
    with pytest.raises(ValueError, match="policy must be GainTransformerSACPolicy"):
        load_hyperparams(DEFAULT_SAC_HYPERPARAMS, ENV_ID, {"policy": "MlpPolicy"}, algo="sac")
    with pytest.raises(ValueError, match="unknown algorithm 'td3'"):
        default_hyperparams("td3")


def test_sac_actor_is_the_gain_transformer() -> None:
    """SAC's deterministic action is tanh(pre-tanh head) = GainTransformer(obs), bit for bit."""
    torch.set_num_threads(1)
    obs_space, act_space = _spaces()
    policy = GainTransformerSACPolicy(obs_space, act_space, lambda _: 1e-4, log_std_init=-1.5)
    gt = policy.gain_transformer
    assert isinstance(gt, GainTransformer) and gt.cfg == ModelConfig()
    assert policy.actor.gain_transformer is gt
    x = torch.randn(7, 16, 20) * 2.0
    with torch.no_grad():
        mean, log_std, _ = policy.actor.get_action_dist_params(x)
        assert torch.equal(mean, gt.head(gt.encode(x)))
        assert torch.equal(torch.tanh(mean), gt(x))
        assert torch.equal(policy._predict(x, deterministic=True), gt(x))
        assert torch.equal(log_std, torch.full((7, 12), -1.5))
        # SB3's predict maps [-1, 1] back onto the action space in float32 (<= 1 ulp of 1)
        action, _ = policy.predict(x.numpy(), deterministic=True)
        assert np.max(np.abs(action - gt(x).numpy())) <= 1e-6
        # a stochastic sample differs and stays in (-1, 1)
        sample = policy._predict(x, deterministic=False)
        assert not torch.equal(sample, gt(x)) and bool(torch.all(sample.abs() < 1))
    # the actor optimizer trains the transformer; the critics share none of its parameters
    gt_ids = {id(p) for p in gt.parameters()}
    actor_opt = {id(p) for g in policy.actor.optimizer.param_groups for p in g["params"]}
    critic_opt = {id(p) for g in policy.critic.optimizer.param_groups for p in g["params"]}
    assert gt_ids <= actor_opt and not (gt_ids & critic_opt)
    assert not (gt_ids & {id(p) for p in policy.critic.parameters()})
    assert not (gt_ids & {id(p) for p in policy.critic_target.parameters()})


def test_sac_policy_refuses_what_it_fixes() -> None:
    """gSDE, an actor net_arch and a mismatched window are refused, naming the problem."""
    obs_space, act_space = _spaces()
    with pytest.raises(ValueError, match="use_sde"):
        GainTransformerSACPolicy(obs_space, act_space, lambda _: 1e-4, use_sde=True)
    with pytest.raises(ValueError, match="net_arch"):
        GainTransformerSACPolicy(obs_space, act_space, lambda _: 1e-4, net_arch=[64])
    with pytest.raises(ValueError, match="window=16"):
        GainTransformerSACPolicy(*_spaces(window=8), lambda _: 1e-4)


@pytest.fixture(scope="module", params=["ppo", "sac"])
def tiny_run(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[str, pathlib.Path, dict]:
    """Train PPO or SAC for 256 steps from scratch; returns (algo, run folder, summary)."""
    algo = request.param
    out = tmp_path_factory.mktemp(algo)
    summary = train(out, ENV_ID, _hp(algo), seed=0, eval_seed=1000, progress=False, algo=algo)
    return algo, out, summary


def test_tiny_run_writes_everything(tiny_run: tuple[str, pathlib.Path, dict]) -> None:
    """The run folder holds the exports, checkpoints, logs, curve and held-out summary."""
    algo, out, summary = tiny_run
    assert summary["steps"] >= 256
    for rel in (
        "regulator/model.json",
        "regulator/model.safetensors",
        "best/regulator/model.json",
        "learning_curve.png",
        "evaluations.npz",
        "logs/progress.csv",
        "heldout.json",
        "config.json",
        f"{algo}_final.zip",
    ):
        assert (out / rel).is_file(), rel
    assert list((out / "checkpoints").glob(f"{algo}_*_steps.zip"))
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    evals = np.load(out / "evaluations.npz")
    assert evals["results"].shape == (2, 2), "two evaluations of the two held-out episodes"
    assert np.all(np.isfinite(evals["results"]))
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["algo"] == algo
    assert cfg["train_seeds"] == [0, 2] and cfg["eval_seeds"] == [1000, 1002]
    held = json.loads((out / "heldout.json").read_text())
    assert np.isfinite(held["rmse_ratio"]) and held["rmse_alpha0_m"] > 0
    if algo == "sac":  # the updates ran (learning_starts 64 < 256 steps) and moved the actor
        log = (out / "logs" / "progress.csv").read_text().splitlines()
        assert "train/actor_loss" in log[0] and len(log) > 1


def test_export_matches_policy_in_rust(tiny_run: tuple[str, pathlib.Path, dict]) -> None:
    """The Rust forward pass of the export equals the PyTorch policy's deterministic action."""
    from quadgain import load_regulator
    from quadgain.sb3 import QuadgainVecEnv

    algo, out, _ = tiny_run
    model = ALGOS[algo].cls.load(out / f"{algo}_final", device="cpu")
    regulator = load_regulator(out / "regulator" / "model.json")
    venv = QuadgainVecEnv(num_envs=4, seed=77, num_threads=1, **env_kwargs_for(ENV_ID, _hp(algo)))
    obs = venv.reset()
    windows = []
    for _ in range(20):  # closed-loop windows (non-zero rows), flown by the policy itself
        action, _ = model.predict(obs, deterministic=True)
        venv.step_async(action)
        obs, *_ = venv.step_wait()
        windows.append(obs.copy())
    batch = np.concatenate(windows)
    torch_alpha, _ = model.predict(batch, deterministic=True)
    with torch.no_grad():
        x = torch.from_numpy(batch)
        gt_alpha = model.policy.gain_transformer(x).numpy()
        assert torch.equal(model.policy._predict(x, deterministic=True), torch.from_numpy(gt_alpha))
    if algo == "ppo":
        assert np.array_equal(torch_alpha, gt_alpha)
    else:  # SAC's predict unscales [-1, 1] onto the action space in float32 (<= 1 ulp of 1)
        assert np.max(np.abs(torch_alpha - gt_alpha)) <= 1e-6
    assert float(np.max(np.abs(gt_alpha))) > 0, "the policy acts"
    rust_alpha = regulator(batch)
    assert rust_alpha.shape == (len(batch), 12)
    assert np.max(np.abs(rust_alpha - torch_alpha)) <= PARITY_TOL
    # the export round-trips into PyTorch bit-exactly as well
    reloaded = load(out / "regulator")
    with torch.no_grad():
        assert torch.equal(reloaded(torch.from_numpy(batch)), torch.from_numpy(gt_alpha))
        # quadgain-export --sb3 takes the same actor out of the saved zip
        assert torch.equal(load_actor(out / f"{algo}_final.zip", algo)(x), torch.from_numpy(gt_alpha))


def test_load_actor_refuses_another_policy(tmp_path: pathlib.Path) -> None:
    """An SB3 zip whose policy is not a GainTransformer policy cannot be exported for Rust."""
    from quadgain.sb3 import QuadgainVecEnv
    from stable_baselines3 import PPO

    venv = QuadgainVecEnv(num_envs=1, seed=0, num_threads=1, scenario="step")
    PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=0).save(tmp_path / "mlp")
    with pytest.raises(ValueError, match="the policy is ActorCriticPolicy, not a GainTransformer policy"):
        load_actor(tmp_path / "mlp.zip", "ppo")


def test_export_flies_in_env_and_cli(
    tiny_run: tuple[str, pathlib.Path, dict],
    quadgain_binary: pathlib.Path,
    tmp_path: pathlib.Path,
) -> None:
    """The Rust regulator flies a short episode in the env and through ``quadgain fly``."""
    from quadgain import load_regulator
    from quadgain.env import QuadgainEnv

    _, out, _ = tiny_run
    regulator = load_regulator(out / "regulator" / "model.json")
    env = QuadgainEnv(scenario="V1_02_medium", perturbation=0.25, wind_scale=2.0)
    obs, _ = env.reset(seed=5)
    for _ in range(60):  # 3 s of flight
        obs, reward, terminated, truncated, info = env.step(regulator(obs))
        assert np.isfinite(reward) and np.all(np.abs(info["alpha"]) < 1)
        assert not (terminated or truncated), info["crash_reason"]
    env.close()
    res = subprocess.run(
        [
            str(quadgain_binary),
            "fly",
            "--controller",
            "hybrid",
            "--regulator",
            str(out / "regulator"),
            "--scenario",
            "V1_02_medium",
            "--seed",
            "5",
            "--duration",
            "3",
            "--json",
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )
    row = json.loads(res.stdout)
    assert row["success"] is True, row


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_init_from_export(tmp_path: pathlib.Path, algo: str) -> None:
    """``--init`` starts the actor from an export's weights and normalisation."""
    from quadgain.sb3 import QuadgainVecEnv

    from training.model import build_model

    src = build_model(seed=9, mean=torch.full((20,), 0.1), std=torch.full((20,), 2.0))
    export(src, tmp_path / "init")
    hp = _hp(algo)
    kw = algo_kwargs(hp, algo)
    venv = QuadgainVecEnv(num_envs=2, seed=0, num_threads=1, **env_kwargs_for(ENV_ID, hp))
    model = make_model(algo, venv, kw, seed=0, init_model=load(tmp_path / "init"))
    x = torch.randn(3, 16, 20)
    with torch.no_grad():
        assert torch.equal(model.policy._predict(x, deterministic=True), src(x))
    small = build_model(ModelConfig(d_model=32, heads=2))
    with pytest.raises(ValueError, match="architecture"):
        make_model(algo, venv, kw, seed=0, init_model=small)


def test_eval_callback_reseeds_the_held_out_env() -> None:
    """Two evaluations of an unchanged policy fly the same held-out episodes.

    SB3's plain ``EvalCallback`` continues the seed streams and flies other episodes.
    """
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.logger import Logger

    from training.rl.callbacks import HeldOutEvalCallback

    hp = load_hyperparams(DEFAULT_HYPERPARAMS, ENV_ID, parse_override(TINY))
    env_kw = {**env_kwargs_for(ENV_ID, hp), "max_episode_steps": 16}
    model = make_model("ppo", make_venv(env_kw, 2, seed=0), algo_kwargs(hp), seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))

    def two_evals(callback: EvalCallback) -> tuple[float, float]:
        callback.init_callback(model)
        callback.on_step()
        first = callback.last_mean_reward
        callback.on_step()
        return first, callback.last_mean_reward

    held = HeldOutEvalCallback(make_venv(env_kw, 2, seed=500), 500, n_eval_episodes=2, eval_freq=1)
    first, second = two_evals(held)
    assert first == second
    plain = EvalCallback(make_venv(env_kw, 2, seed=500), n_eval_episodes=2, eval_freq=1)
    first_plain, second_plain = two_evals(plain)
    assert first_plain == first, "the first evaluation flies seeds 500, 501 either way"
    assert second_plain != first_plain


def test_sac_same_seed_same_actor() -> None:
    """Two SAC runs with the same seed (warm-up, sampling, replay, updates) end bit-identical."""
    from quadgain.sb3 import QuadgainVecEnv

    hp = _hp("sac")
    kw = {**algo_kwargs(hp, "sac"), "learning_starts": 32, "batch_size": 16}
    env_kw = {**env_kwargs_for(ENV_ID, hp), "max_episode_steps": 24}

    def run() -> dict[str, torch.Tensor]:
        venv = QuadgainVecEnv(num_envs=2, seed=3, num_threads=1, **env_kw)
        model = make_model("sac", venv, kw, seed=3)
        model.learn(total_timesteps=96)
        return model.policy.state_dict()

    first, second = run(), run()
    assert first.keys() == second.keys()
    assert all(torch.equal(first[k], second[k]) for k in first)
    init = GainTransformerSACPolicy(*_spaces(), lambda _: 1e-4).state_dict()
    assert not torch.equal(
        first["actor.gain_transformer.head.weight"], init["actor.gain_transformer.head.weight"]
    )
