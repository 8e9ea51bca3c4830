"""Bad input is refused by name, and the env API follows Gymnasium's and SB3's conventions
(issue 11): action shapes, snapshots, seeding, pickling, partial reset, infos, limits."""

from __future__ import annotations

import copy
import json
import pickle
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import quadgain
from quadgain import _core
from quadgain.env import QuadgainEnv
from quadgain.sb3 import QuadgainVecEnv
from quadgain.vector import QuadgainVectorEnv

def single_info_keys() -> set[str]:
    """The step-info keys of the single env (the contract the vector infos follow)."""
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    keys = set(env.step(np.zeros(12))[4])
    assert {"mpc_status", "alpha", "crash_reason", "position_error_m"} <= keys
    return keys


def actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, size=(n, 12))


# -- 1. action shapes and dtypes -------------------------------------------------------------


@pytest.mark.parametrize("shape", [(1, 12), (12, 1), (3, 4), (11,), (24,)])
def test_single_env_refuses_wrong_action_shapes(shape):
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    with pytest.raises(quadgain.InvalidActionError, match=rf"shape \({shape[0]},.*expected \(12,\)"):
        env.step(np.zeros(shape))


@pytest.mark.parametrize("bad", [np.zeros(12, dtype=bool), np.array(["0.1"] * 12), np.zeros(12, dtype=complex), [None] * 12])
def test_single_env_refuses_non_numeric_actions(bad):
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    with pytest.raises(quadgain.InvalidActionError, match="dtype"):
        env.step(bad)


def test_integer_and_list_actions_are_accepted():
    """An int array and a list act as the float action of the same values: the env applies
    their projection into the certified box (``info["alpha"]``) and the flight is
    bit-identical to the float actions' flight."""

    def fly(actions):
        env = QuadgainEnv(scenario="step")
        env.reset(seed=0)
        steps = [env.step(a) for a in actions]
        bounds = env.alpha_bounds()
        env.close()
        return steps, bounds

    # int zeros, a list inside [-1, 1], int ones (the box's upper edge binds), ints beyond it
    given = [np.zeros(12, dtype=np.int64), [0.5] * 12, np.ones(12, dtype=np.int32), [-3] * 12]
    as_float = [np.asarray(a, dtype=np.float64) for a in given]
    got, (lo, hi) = fly(given)
    ref, _ = fly(as_float)
    for a, (obs, reward, terminated, truncated, info), (obs_f, reward_f, *ends_f, info_f) in zip(
            as_float, got, ref, strict=True):
        assert obs.dtype == np.float32 and np.array_equal(obs, obs_f)
        assert reward == reward_f and [terminated, truncated] == ends_f
        applied = np.asarray(info["alpha"])
        assert np.array_equal(applied, np.asarray(info_f["alpha"]))
        assert np.array_equal(applied, np.clip(np.clip(a, -1.0, 1.0), lo, hi)), (a, applied)
    assert np.any(np.asarray(got[1][4]["alpha"]) == 0.5), "0.5 inside the box is applied as it is"
    assert np.array_equal(got[2][4]["alpha"], np.minimum(1.0, hi)), "int 1 lands on the box's upper edge"
    assert np.array_equal(got[3][4]["alpha"], lo), "-3 is clipped to -1, then to the box's lower edge"


@pytest.mark.parametrize("shape", [(12, 2), (24,), (2, 12, 1), (1, 12)])
def test_vector_envs_refuse_wrong_action_shapes(shape):
    venv = QuadgainVectorEnv(num_envs=2, scenario="step")
    venv.reset(seed=0)
    with pytest.raises(quadgain.InvalidActionError, match=r"expected \(2, 12\)"):
        venv.step(np.zeros(shape))
    with pytest.raises(quadgain.InvalidActionError, match="dtype.*got bool"):
        venv.step(np.zeros((2, 12), dtype=bool))
    sb3 = QuadgainVecEnv(num_envs=2, scenario="step", seed=0)
    sb3.reset()
    with pytest.raises(quadgain.InvalidActionError, match=r"expected \(2, 12\)"):
        sb3.step_async(np.zeros(shape))
    with pytest.raises(quadgain.InvalidActionError, match="dtype"):
        sb3.step(np.full((2, 12), "x"))


# -- 2. snapshots belong to one configuration ------------------------------------------------


def test_snapshot_into_other_config_is_refused():
    hybrid = QuadgainEnv(scenario="step")
    hybrid.reset(seed=0)
    hybrid.step(np.zeros(12))
    snap = hybrid.snapshot()
    no_hinf = QuadgainEnv(scenario="step", controller="hybrid-no-hinf")
    with pytest.raises(quadgain.SnapshotError, match="another env configuration"):
        no_hinf.restore(snap)
    track = gym.make("quadgain/Track-v0")
    track.reset(seed=0)
    step = gym.make("quadgain/Step-v0")
    with pytest.raises(quadgain.SnapshotError, match="another env configuration"):
        step.unwrapped.restore(track.unwrapped.snapshot())


def test_snapshot_unknown_keys_version_and_counters_are_refused():
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    good = json.loads(env.snapshot())
    assert good["version"] == _core.SNAPSHOT_VERSION
    cases = {
        "bogus": ({**good, "bogus": 1}, "bogus"),
        "version": ({**good, "version": 99}, "version 99"),
        "steps": ({**good, "steps": 10**19}, "beyond the episode's limit"),
        "negative": ({**good, "steps": -1}, "steps"),
        "huge": ({**good, "steps": 10**30}, "malformed"),
    }
    for name, (doc, match) in cases.items():
        with pytest.raises(quadgain.SnapshotError, match=match):
            env.restore(json.dumps(doc).encode())
    env.restore(json.dumps(good).encode())


def test_vector_per_env_snapshot_matches_single_env():
    venv = QuadgainVectorEnv(num_envs=2, scenario="step")
    venv.reset(seed=3)
    single = QuadgainEnv(scenario="step")
    single.reset(seed=0)
    single.restore(venv.snapshot(1))
    acts = actions(10)
    for a in acts:
        obs, rew, *_ = venv.step(np.stack([a, a]))
        o, r, *_ = single.step(a)
        assert np.array_equal(obs[1], o) and rew[1] == r
    venv.restore(0, single.snapshot())
    assert venv.get_attr("elapsed_steps") == (10, 10)
    with pytest.raises(IndexError, match="out of range"):
        venv.snapshot(2)


# -- 3. one seeding rule ---------------------------------------------------------------------


def test_vector_env_i_equals_single_env_seeded_s_plus_i_across_episodes():
    n, s, steps = 3, 21, 14
    venv = QuadgainVectorEnv(num_envs=n, scenario="step", max_episode_steps=5)
    obs_v, info_v = venv.reset(seed=s)
    singles = [gym.make("quadgain/Step-v0", max_episode_steps=5) for _ in range(n)]
    firsts = [e.reset(seed=s + i) for i, e in enumerate(singles)]
    for i, (o, info) in enumerate(firsts):
        assert np.array_equal(obs_v[i], o) and info_v["seed"][i] == info["seed"]
    acts = actions(steps)
    done = [False] * n
    for k in range(steps):
        ov, rv, tv, uv, _ = venv.step(np.stack([acts[k]] * n))
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP: the vector env resets on the step after the end
                o, _ = e.reset()
                r, t, u = 0.0, False, False
            else:
                o, r, t, u, _ = e.step(acts[k])
            done[i] = t or u
            assert np.array_equal(ov[i], o) and rv[i] == r and (tv[i], uv[i]) == (t, u), (i, k)


def test_sb3_seed_kwarg_equals_seed_then_reset():
    a = QuadgainVecEnv(num_envs=2, scenario="step", seed=7)
    b = QuadgainVecEnv(num_envs=2, scenario="step")
    b.seed(7)
    assert np.array_equal(a.reset(), b.reset())
    single = QuadgainEnv(scenario="step")
    assert np.array_equal(a.reset_infos[1]["seed"], single.reset(seed=8)[1]["seed"])
    for act in actions(6):
        a.step_async(np.stack([act, act]))
        b.step_async(np.stack([act, act]))
        oa, ra, *_ = a.step_wait()
        ob, rb, *_ = b.step_wait()
        o, r, *_ = single.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(oa[1], o)


def test_make_vec_reset_accepts_seed_lists_and_ints():
    envs = gym.make_vec("quadgain/Step-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs_list, info = envs.reset(seed=[1, 2, 3])
    obs_int, _ = envs.reset(seed=1)
    assert np.array_equal(obs_list, obs_int)
    assert list(info["seed"]) == [QuadgainEnv(scenario="step").reset(seed=s)[1]["seed"] for s in (1, 2, 3)]
    envs.reset(seed=[None, 5, np.int64(6)])
    with pytest.raises(ValueError, match="2 seeds for 3 envs"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"seed\[0\] must be at least 0"):
        envs.reset(seed=[-1, 2, 3])


def first_obs_in_fresh_process(kind: str) -> str:
    code = (
        "import numpy as np, quadgain\n"
        "from quadgain.env import QuadgainEnv\nfrom quadgain.vector import QuadgainVectorEnv\n"
        f"e = QuadgainEnv(perturbation=0.3) if {kind!r} == 'single' else QuadgainVectorEnv(num_envs=1, perturbation=0.3)\n"
        "print(e.reset()[1]['seed'])"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_unseeded_envs_differ_across_processes(kind):
    assert first_obs_in_fresh_process(kind) != first_obs_in_fresh_process(kind)


# -- 4. pickle, deepcopy, cloudpickle --------------------------------------------------------


def continue_both(a, b, acts, vector: bool = False):
    for act in acts:
        x = act if not vector else np.stack([act] * a.num_envs)
        assert data_equivalence(strip_timing(a.step(x)), strip_timing(b.step(x)), exact=True)


def strip_timing(out):
    return out[:4]


@pytest.mark.parametrize("dumps_loads", ["pickle", "deepcopy", "cloudpickle"])
def test_envs_copy_and_continue_bit_identically(dumps_loads):
    if dumps_loads == "cloudpickle":
        cloudpickle = pytest.importorskip("cloudpickle")
        clone = lambda x: cloudpickle.loads(cloudpickle.dumps(x))  # noqa: E731
    elif dumps_loads == "pickle":
        clone = lambda x: pickle.loads(pickle.dumps(x))  # noqa: E731
    else:
        clone = copy.deepcopy
    env = gym.make("quadgain/Step-v0", perturbation=0.2)
    env.reset(seed=4)
    continue_both(env, env, [])
    for act in actions(7):
        env.step(act)
    twin = clone(env)
    continue_both(env, twin, actions(20, 1))
    assert data_equivalence(env.reset(), twin.reset(), exact=True), "the episode stream is copied too"

    venv = QuadgainVectorEnv(num_envs=2, scenario="step", max_episode_steps=4)
    venv.reset(seed=1)
    venv.step(actions(2))
    vtwin = clone(venv)
    continue_both(venv, vtwin, actions(9, 2), vector=True)

    sb3 = QuadgainVecEnv(num_envs=2, scenario="step", max_episode_steps=4, seed=2)
    sb3.reset()
    stwin = clone(sb3)
    for act in actions(9, 3):
        a = np.stack([act, act])
        oa, ra, da, _ = sb3.step(a)
        ob, rb, db, _ = stwin.step(a)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)


# -- 5. partial reset and options ------------------------------------------------------------


def test_reset_mask_resets_only_the_masked_envs():
    venv = QuadgainVectorEnv(num_envs=3, scenario="step")
    obs0, _ = venv.reset(seed=0)
    for act in actions(5):
        obs, *_ = venv.step(np.stack([act] * 3))
    mask = np.array([False, True, False])
    obs_r, info = venv.reset(seed=0, options={"reset_mask": mask})
    assert np.array_equal(obs_r[1], obs0[1]), "env 1 restarted with its seed 0 + 1"
    assert np.array_equal(obs_r[0], obs[0]) and np.array_equal(obs_r[2], obs[2])
    assert list(info["_seed"]) == [False, True, False] and info["scenario"][1] == "step"
    assert venv.get_attr("elapsed_steps") == (5, 0, 5)
    with pytest.raises(ValueError, match="reset_mask.*dtype bool"):
        venv.reset(options={"reset_mask": np.array([0, 1, 0])})
    with pytest.raises(ValueError, match="reset_mask.*at least one True"):
        venv.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(ValueError, match=r"reset_mask.*shape \(3,\)"):
        venv.reset(options={"reset_mask": np.ones(2, dtype=bool)})


def test_numpy_options_are_accepted_and_unknown_keys_named():
    env = QuadgainEnv(scenario="step", perturbation=0.25)
    _, info = env.reset(seed=0, options={"wind_scale": np.float32(0.5), "perturbation": {"mass_scale": np.float64(1.1)}})
    assert info["scenario"] == "step"
    with pytest.raises(ValueError, match="colour"):
        env.reset(options={"colour": 1})
    with pytest.raises(ValueError, match=r"options\.wind_scale must be finite"):
        env.reset(options={"wind_scale": np.nan})
    venv = QuadgainVectorEnv(num_envs=2, scenario="step")
    venv.reset(options={"wind_scale": np.float64(0.0), "reset_mask": np.array([True, False])})


# -- 6. infos, call / get_attr / set_attr, env_method ----------------------------------------


def test_vector_infos_carry_the_single_env_keys():
    venv = QuadgainVectorEnv(num_envs=2, scenario="step")
    _, rinfo = venv.reset(seed=0)
    assert set(rinfo) >= {"scenario", "seed", "_scenario", "_seed"}
    _, _, _, _, info = venv.step(np.zeros((2, 12)))
    keys = single_info_keys()
    assert keys <= set(info)
    for k in keys:
        assert info[f"_{k}"].all() and len(info[k]) == 2, k
    assert info["alpha"].shape == (2, 12) and info["position"].shape == (2, 3)
    assert info["mpc_status"].dtype == object and info["crash_reason"][0] is None
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    single = env.step(np.zeros(12))[4]
    assert info["mpc_status"][0] == single["mpc_status"]
    assert np.array_equal(info["alpha"][0], single["alpha"])


def test_vector_call_get_attr_set_attr():
    venv = QuadgainVectorEnv(num_envs=2, scenario="step")
    venv.reset(seed=0)
    assert venv.get_attr("scenario_name") == ("step", "step")
    assert venv.call("window") == (16, 16)
    assert len(venv.call("snapshot")) == 2
    venv.set_attr("report_timing", [True, True])
    assert "mpc_solve_time_us" in venv.step(np.zeros((2, 12)))[4]
    with pytest.raises(AttributeError, match="nonexistent"):
        venv.get_attr("nonexistent")
    with pytest.raises(AttributeError, match="window"):
        venv.set_attr("window", 8)


def test_sb3_infos_and_env_methods():
    sb3 = QuadgainVecEnv(num_envs=2, scenario="step", seed=0)
    sb3.reset()
    assert sb3.reset_infos[0]["scenario"] == "step"
    _, _, _, infos = sb3.step(np.zeros((2, 12)))
    assert all(single_info_keys() <= set(i) for i in infos)
    snaps = sb3.env_method("snapshot")
    sb3.step(np.zeros((2, 12)))
    sb3.env_method("restore", snaps[0], indices=[0, 1])
    assert sb3.get_attr("elapsed_steps") == [1, 1]
    assert sb3.env_is_wrapped(gym.Wrapper) == [False, False]
    with pytest.raises(AttributeError, match="render"):
        sb3.env_method("render")


# -- 7. the single env's step releases the GIL ----------------------------------------------


def test_single_step_releases_the_gil():
    env = QuadgainEnv()
    env.reset(seed=0)
    ticks = 0
    stop = threading.Event()

    def count():
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0)

    t = threading.Thread(target=count)
    old = sys.getswitchinterval()
    sys.setswitchinterval(5.0)  # a thread holding the GIL keeps it for 5 s
    try:
        t.start()
        start = time.perf_counter()
        steps = 0
        while time.perf_counter() - start < 0.5:
            _, _, term, trunc, _ = env.step(np.zeros(12))
            steps += 1
            if term or trunc:
                env.reset()
        elapsed = time.perf_counter() - start
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(old)
    assert ticks > steps // 4, f"the counter ran {ticks} times during {steps} steps ({elapsed:.2f} s)"


# -- 8. human rendering without a display ----------------------------------------------------


def test_human_render_without_display_warns_once(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MPLBACKEND", "agg")
    with pytest.warns(UserWarning, match="no display"):
        env = QuadgainEnv(scenario="step", render_mode="human")
    env.reset(seed=0)  # no second warning (pytest turns warnings into errors)
    env.step(np.zeros(12))
    assert env.render() is None and env._renderer is None


# -- 9. size guards --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 100_000}, "num_envs must be at most 4096"),
        ({"num_envs": 0}, "num_envs must be at least 1"),
        ({"num_envs": 2.5}, "num_envs must be an int"),
        ({"num_threads": 10_000}, "num_threads must be at most 256"),
        ({"num_threads": -1}, "num_threads must be at least 1"),
        ({"num_threads": True}, "num_threads must be an int"),
        ({"num_envs": 4096, "window": 4096}, r"num_envs \* window \* 20 \(observation floats\) = 335544320 is beyond the limit"),
    ],
)
def test_size_guards_are_named(kwargs, match):
    for cls in (QuadgainVectorEnv, QuadgainVecEnv):
        start = time.perf_counter()
        with pytest.raises(ValueError, match=match):
            cls(scenario="step", **kwargs)
        assert time.perf_counter() - start < 1.0, "refused before building"
    assert _core.MAX_NUM_ENVS == 4096 and _core.MAX_NUM_THREADS == 256


# -- 10. order errors ------------------------------------------------------------------------


def test_step_before_reset_and_step_wait_without_step_async():
    with pytest.raises(gym.error.ResetNeeded):
        QuadgainEnv(scenario="step").step(np.zeros(12))
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("quadgain/Step-v0").step(np.zeros(12))
    with pytest.raises(gym.error.ResetNeeded):
        QuadgainVectorEnv(num_envs=2, scenario="step").step(np.zeros((2, 12)))
    sb3 = QuadgainVecEnv(num_envs=2, scenario="step")
    with pytest.raises(gym.error.ResetNeeded):
        sb3.step_async(np.zeros((2, 12)))
    sb3.reset()
    with pytest.raises(gym.error.NoAsyncCallError, match="step_async"):
        sb3.step_wait()
    assert issubclass(quadgain.NoAsyncCallError, quadgain.QuadgainError)


# -- 11. errors name the field ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"perturbation": float("nan")}, "perturbation must be finite"),
        ({"wind_scale": (1.0, float("inf"))}, r"wind_scale\[1\] must be finite"),
        ({"reward": {"error_scale_m": float("nan")}}, r"reward\.error_scale_m must be finite"),
        ({"scenario": None, "scenario_json": {"name": "x", "duration_s": float("inf")}}, r"scenario_json\.duration_s must be finite"),
        ({"window": 2.7}, "window must be an int, got float"),
        ({"window": "16"}, "window must be an int, got str"),
        ({"window": True}, "window must be an int, got bool"),
        ({"scenarios": []}, "scenarios is empty"),
        ({"scenario_json": {"name": "x"}}, "scenario and scenario_json are both given"),
        ({"scenario": None, "scenarios": ["step"], "scenario_json": {"name": "x"}}, "scenarios and scenario_json"),
        ({"wind_scale": (1.0, 2.0, 3.0)}, "wind_scale must be a number or a pair"),
        ({"wind_scale": "2"}, "wind_scale must be a number"),
        ({"controller": 3}, "unknown controller 3"),
        ({"controller": "se3"}, "'se3' does not adapt its gains, so the action would be ignored"),
        ({"controller": "indi"}, "'indi' does not adapt its gains, so the action would be ignored"),
        ({"controller": "l1-se3"}, "'l1-se3' does not adapt its gains, so the action would be ignored"),
        ({"controller": "cascade-pid"}, "'cascade-pid' does not adapt its gains"),
    ],
)
def test_kwargs_errors_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quadgain/Track-v0", **kwargs)


def test_wind_scale_scalar_and_scenarios_str():
    a = QuadgainEnv(scenario="step", wind_scale=2.0)
    b = QuadgainEnv(scenario="step", wind_scale=(2.0, 2.0))
    assert data_equivalence(a.reset(seed=1), b.reset(seed=1), exact=True)
    assert QuadgainEnv(scenarios="step", scenario=None).reset(seed=0)[1]["scenario"] == "step"


def test_plant_dt_names_plant_dt_not_physics_hz():
    doc = json.loads(json.dumps(_builtin_step_json()))
    doc["plant"] = {"dt": 0.05}
    with pytest.raises(quadgain.ScenarioError, match=r"scenario_json\.plant\.dt.*0\.001 s") as e:
        QuadgainEnv(scenario_json=doc)
    assert not str(e.value).startswith("physics_hz")


def _builtin_step_json() -> dict:
    env = QuadgainEnv(scenario="step")
    env.reset(seed=0)
    return json.loads(env.snapshot())["scenario"]
