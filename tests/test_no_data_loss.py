"""Issue 21 on the Python side: outputs never replace inputs and a busy folder is refused
(``write_study_report``), Ctrl-C stops ``fly_study_jobs``, the silently-accepted inputs are
refused by name, bare Python errors are the package's own, and ``restore()`` works in a fresh
env. The generated cases (hypothesis) are bounded to a few seconds on two cores."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quadgain
from quadgain import _core
from quadgain.env import QuadgainEnv
from quadgain.sb3 import QuadgainVecEnv
from quadgain.vector import QuadgainVectorEnv

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

HOVER = {"name": "hover", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 2.0}}


def _one_row() -> list[str]:
    spec = {"controllers": ["cascade-pid"], "euroc": {"seeds": 0}, "sweep": {"seeds": 0}, "monte_carlo": {"flights": 0},
            "urban_canyon": {"scenario": "urban_canyon", "seeds": 0}, "step": {"scenario": "step", "seeds": 1}, "aqb": {"flights": 0}}
    jobs = list(_core.study_plan(json.dumps(spec)))
    assert len(jobs) == 1
    return list(_core.fly_study_jobs(jobs, None, 1))


@pytest.fixture(scope="module")
def row() -> list[str]:
    return _one_row()


# --- data loss -------------------------------------------------------------------------------


@pytest.mark.parametrize("link", ["same", "hard", "symlink"])
def test_write_study_report_never_replaces_an_input(tmp_path, row, link):
    victim = tmp_path / "my_spec.json"
    victim.write_text('{"controllers": ["se3"]}')
    target = tmp_path / "rows.json"
    if link == "same":
        victim = target
        victim.write_text('{"controllers": ["se3"]}')
    elif link == "hard":
        os.link(victim, target)
    else:
        target.symlink_to(victim)
    before = victim.read_bytes()
    with pytest.raises(quadgain.OutputError, match="it is the input"):
        _core.write_study_report(row, str(tmp_path), [str(victim)])
    assert victim.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def test_a_busy_report_folder_is_refused_by_name(tmp_path, row):
    lock = open(tmp_path / ".quadgain.lock", "a")  # noqa: SIM115 (held for the test)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(quadgain.OutputError, match="busy"):
            _core.write_study_report(row, str(tmp_path))
        assert not (tmp_path / "rows.json").exists()
    finally:
        lock.close()
    _core.write_study_report(row, str(tmp_path))
    assert len(json.loads((tmp_path / "rows.json").read_text())) == 1


def test_a_report_of_no_rows_is_refused(tmp_path):
    with pytest.raises(quadgain.ConfigError, match="rows is empty"):
        _core.write_study_report([], str(tmp_path))
    assert not (tmp_path / "rows.json").exists()


@pytest.mark.timeout(120)  # uninterrupted, the call flies 5000 flights (about 200 s)
def test_ctrl_c_stops_fly_study_jobs_between_flights():
    # far more flights than the test's timeout allows: only an interrupted call returns in time
    spec = {"controllers": ["mpc-pid"], "euroc": {"seeds": 0}, "sweep": {"seeds": 0}, "monte_carlo": {"flights": 0},
            "urban_canyon": {"scenario": "urban_canyon", "seeds": 5000}, "step": {"scenario": "step", "seeds": 0}, "aqb": {"flights": 0}}
    jobs = list(_core.study_plan(json.dumps(spec)))
    # Python's own Ctrl-C handler for the call: a test run earlier in this process may have left
    # another one installed (Ray defers SIGINT inside some of its calls), and then the signal
    # never reaches the extension's check
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _core.fly_study_jobs(jobs, None, 1)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


# --- silently accepted ------------------------------------------------------------------------


@SETTINGS
@given(flag=st.one_of(st.text(max_size=5), st.integers(-2, 2), st.floats(), st.lists(st.booleans(), min_size=1, max_size=3)))
def test_report_timing_takes_a_bool_only(flag):
    for make in (lambda: QuadgainEnv(report_timing=flag), lambda: QuadgainVectorEnv(num_envs=1, report_timing=flag),
                 lambda: QuadgainVecEnv(num_envs=1, report_timing=flag)):
        with pytest.raises(quadgain.ConfigError, match="report_timing"):
            make()


def test_array_valued_flags_are_config_errors():
    with pytest.raises(quadgain.ConfigError, match="report_timing"):
        QuadgainEnv(report_timing=np.array([True, False]))
    with pytest.raises(quadgain.ConfigError, match="render_mode"):
        QuadgainEnv(render_mode=np.array(["rgb_array"]))
    env = QuadgainVectorEnv(num_envs=2)
    with pytest.raises(quadgain.ConfigError, match="report_timing"):
        env.set_attr("report_timing", [np.array([1, 0]), True])


@SETTINGS
@given(scale=st.floats(min_value=-1e13, max_value=1e13, allow_nan=False))
def test_wind_scale_is_bounded_like_the_cli(scale):
    if 0 <= scale <= 100:
        QuadgainEnv(wind_scale=scale, scenario="hover")
    else:
        with pytest.raises(quadgain.ConfigError, match="wind_scale"):
            QuadgainEnv(wind_scale=scale, scenario="hover")


@SETTINGS
@given(seed=st.one_of(st.integers(max_value=-1), st.floats(allow_nan=False), st.text(max_size=3)))
def test_sb3_seeds_are_checked_as_the_single_envs(seed):
    with pytest.raises(quadgain.ConfigError, match="seed"):
        QuadgainEnv(scenario="hover").reset(seed=seed)
    with pytest.raises(quadgain.ConfigError, match="seed"):
        QuadgainVecEnv(num_envs=2, scenario="hover").seed(seed)
    with pytest.raises(quadgain.ConfigError, match="seed"):
        QuadgainVecEnv(num_envs=2, scenario="hover", seed=seed)


def test_a_reference_faster_than_the_limit_is_refused():
    doc = {"name": "fast", "path": {"kind": "circle", "center": [0, 0, 1], "radius_m": 1.0, "speed_mps": 2.0, "duration_s": 100.0},
           "path_options": {"time_scale": 100.0}}
    with pytest.raises(quadgain.ScenarioError, match="MAX_REFERENCE_SPEED_MPS"):
        QuadgainEnv(scenario=None, scenario_json=doc)


# --- the package's own errors -----------------------------------------------------------------


def test_deep_or_self_referencing_scenario_json_is_a_config_error():
    deep: dict = {}
    node = deep
    for _ in range(200):
        node["x"] = {}
        node = node["x"]
    with pytest.raises(quadgain.ConfigError, match="nested deeper"):
        QuadgainEnv(scenario=None, scenario_json={"name": "d", "path": deep})
    loop: dict = {"name": "loop"}
    loop["path"] = loop
    with pytest.raises(quadgain.ConfigError, match="nested deeper"):
        QuadgainEnv(scenario=None, scenario_json=loop)


@SETTINGS
@given(snap=st.one_of(st.text(max_size=20), st.integers(), st.none(), st.lists(st.integers(0, 255), max_size=4)))
def test_restore_of_a_non_snapshot_is_a_snapshot_error(snap):
    env = QuadgainEnv(scenario="hover")
    with pytest.raises(quadgain.SnapshotError):
        env.restore(snap)
    vec = QuadgainVectorEnv(num_envs=1, scenario="hover")
    with pytest.raises(quadgain.SnapshotError):
        vec.restore(0, snap)


@SETTINGS
@given(index=st.one_of(st.integers(-(2**65), -1), st.integers(2, 2**65)))
def test_out_of_range_env_indices_are_env_index_errors(index):
    vec = QuadgainVectorEnv(num_envs=2, scenario="hover")
    with pytest.raises(quadgain.EnvIndexError):
        vec.snapshot(index)
    sb3 = QuadgainVecEnv(num_envs=2, scenario="hover")
    with pytest.raises(quadgain.EnvIndexError):
        sb3.get_attr("episode_seed", indices=index)
    with pytest.raises(quadgain.EnvIndexError):
        sb3.get_attr("episode_seed", indices=[0, index])


# --- valid use --------------------------------------------------------------------------------


def test_restore_into_a_fresh_env_continues_from_the_snapshot():
    a = QuadgainEnv(scenario="hover")
    a.reset(seed=3)
    action = np.zeros(12)
    for _ in range(3):
        a.step(action)
    snap = a.snapshot()
    b = QuadgainEnv(scenario="hover")
    b.restore(snap)  # no reset before: the snapshot is the episode
    for _ in range(5):
        oa, ra, ta, tra, _ = a.step(action)
        ob, rb, tb, trb, _ = b.step(action)
        np.testing.assert_array_equal(oa, ob)
        assert (ra, ta, tra) == (rb, tb, trb)
    # and the seed stream continues as the original's
    assert a.reset()[1]["seed"] == b.reset()[1]["seed"]


def test_the_output_error_is_an_os_error():
    assert issubclass(quadgain.OutputError, OSError)
    assert issubclass(quadgain.EnvIndexError, IndexError)
