"""Property-based tests of the Python env API (hypothesis): for any generated constructor
argument, reset option, action or snapshot, the env either raises a named error (a
``quadgain.exceptions`` class, ``ValueError`` or ``TypeError``, with a message) or returns a
finite, documented result. Bounded to about a minute on two cores."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import quadgain
from quadgain.env import QuadgainEnv
from quadgain.sb3 import QuadgainVecEnv
from quadgain.vector import QuadgainVectorEnv

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMED = (quadgain.QuadgainError, ValueError, TypeError)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    floats,
    st.text(max_size=8),
    st.lists(floats, max_size=3),
    st.dictionaries(st.text(max_size=6), floats, max_size=2),
)


def assert_named(e: BaseException) -> None:
    assert isinstance(e, NAMED), f"{type(e).__name__}: {e}"
    assert str(e), f"{type(e).__name__} without a message"


def assert_finite_obs(obs: np.ndarray, window: int) -> None:
    assert obs.shape[-2:] == (window, 20) and obs.dtype == np.float32
    assert np.isfinite(obs).all() and (np.abs(obs) <= quadgain.FEATURE_CLIP).all()


@pytest.fixture(scope="module")
def env() -> QuadgainEnv:
    e = QuadgainEnv(scenario="step", perturbation=0.2)
    e.reset(seed=0)
    return e


kwargs_strategy = st.fixed_dictionaries(
    {},
    optional={
        "scenario": st.one_of(st.sampled_from([None, "step", "V1_02_medium", "Nowhere", ""]), junk),
        "scenarios": st.one_of(st.sampled_from([None, "step", [], ["step", "V2_01_easy"], ["step", 3]]), junk),
        "scenario_json": st.sampled_from([None, 3, "x", [], {"bogus": 1}, {"plant": {"dt": float("nan")}}]),
        "controller": st.one_of(st.sampled_from(["hybrid", "hybrid-no-smdob", "pid-only"]), junk),
        "window": st.one_of(st.integers(-3, 10**12), junk),
        "perturbation": st.one_of(st.floats(-1, 1), junk),
        "wind_scale": st.one_of(st.tuples(floats, floats), junk),
        "reward": st.one_of(st.dictionaries(st.sampled_from(["error_scale_m", "crash_penalty", "nope"]), junk, max_size=2), junk),
    },
)


@SETTINGS
@given(kwargs=kwargs_strategy)
def test_constructor_kwargs(kwargs):
    try:
        e = QuadgainEnv(**kwargs)
    except Exception as err:  # noqa: BLE001 - the property is about which exceptions
        assert_named(err)
        return
    obs, info = e.reset(seed=1)
    assert_finite_obs(obs, e.window)
    assert isinstance(info["seed"], int) and info["scenario"] in quadgain.SCENARIOS


options_strategy = st.one_of(
    junk,
    st.dictionaries(
        st.sampled_from(["scenario", "wind_scale", "perturbation", "unknown_key"]),
        st.one_of(
            junk,
            st.sampled_from(["step", "V1_02_medium"]),
            st.builds(np.float32, st.floats(0, 3, width=32)),
            st.fixed_dictionaries({}, optional={"mass_scale": junk, "kf_scale": st.floats(0.5, 1.5)}),
        ),
        max_size=3,
    ),
)


@SETTINGS
@given(options=options_strategy, seed=st.one_of(st.none(), st.integers(-5, 2**70), junk))
def test_reset_options_and_seeds(env, options, seed):
    try:
        obs, info = env.reset(seed=seed, options=options)
    except Exception as err:  # noqa: BLE001
        if not isinstance(err, quadgain.QuadgainError):
            # Gymnasium's own seed check (gymnasium.error.Error) is named too
            import gymnasium

            if isinstance(err, gymnasium.error.Error):
                return
        assert_named(err)
        return
    assert_finite_obs(obs, env.window)
    assert 0 <= info["seed"] < 2**64


actions_strategy = st.one_of(
    hnp.arrays(
        dtype=st.sampled_from([np.float64, np.float32, np.int32, np.bool_, np.complex64, np.dtype("U3")]),
        shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=13),
    ),
    hnp.arrays(dtype=np.float64, shape=st.just((12,)), elements=floats),
    st.lists(junk, max_size=13),
    junk,
)


@SETTINGS
@given(action=actions_strategy)
def test_actions(env, action):
    if env._core.elapsed_steps >= env._core.episode_periods - 1:
        env.reset()
    try:
        obs, reward, terminated, truncated, info = env.step(action)
    except quadgain.EpisodeFinishedError:
        env.reset()
        return
    except Exception as err:  # noqa: BLE001
        assert_named(err)
        return
    a = np.asarray(action)
    assert a.shape == (12,) and a.dtype.kind in "fiu" and np.isfinite(a.astype(np.float64)).all()
    assert_finite_obs(obs, env.window)
    assert math.isfinite(reward) and reward <= 1.0
    lo, hi = env.alpha_bounds()
    assert np.array_equal(info["alpha"], np.clip(np.clip(a.astype(np.float64), -1, 1), lo, hi))
    if terminated or truncated:
        env.reset()


@st.composite
def snapshots(draw):
    """Random bytes, or a real snapshot with one field replaced, removed or added."""
    if draw(st.booleans()):
        return draw(st.binary(max_size=256))
    e = QuadgainEnv(scenario="step")
    e.reset(seed=draw(st.integers(0, 5)))
    doc = json.loads(e.snapshot())
    key = draw(st.sampled_from([*doc, "extra"]))
    if draw(st.booleans()):
        doc.pop(key, None)
    else:
        doc[key] = draw(st.one_of(junk, st.integers(0, 2**64 - 1)))
    # NaN and infinity have no JSON spelling: Python writes them as NaN / Infinity, which the
    # core must refuse as malformed
    return json.dumps(doc).encode()


@SETTINGS
@given(data=snapshots())
def test_snapshot_bytes(env, data):
    good = env.snapshot()
    try:
        env.restore(data)
    except Exception as err:  # noqa: BLE001
        assert isinstance(err, quadgain.SnapshotError), f"{type(err).__name__}: {err}"
        assert str(err)
    else:
        assert env._core.elapsed_steps <= env._core.episode_periods
    env.restore(good)
    env.step(np.zeros(12))


@settings(max_examples=25, deadline=None)
@given(
    num_envs=st.sampled_from([-1, 0, 1, 2, 4097, 10**6, 2.5, "2", True, None]),
    num_threads=st.sampled_from([None, -1, 0, 1, 3, 257, 10**4, 1.5, "1"]),
    seed=st.sampled_from([None, 0, -1, 2**64, 3.0]),
)
def test_vector_sizes(num_envs, num_threads, seed):
    for make in (
        lambda: QuadgainVectorEnv(num_envs=num_envs, num_threads=num_threads, scenario="step"),
        lambda: QuadgainVecEnv(num_envs=num_envs, num_threads=num_threads, scenario="step", seed=seed),
    ):
        try:
            venv = make()
        except Exception as err:  # noqa: BLE001
            assert_named(err)
            continue
        assert 1 <= venv.num_envs <= quadgain._core.MAX_NUM_ENVS
        assert 1 <= venv.num_threads <= quadgain._core.MAX_NUM_THREADS
