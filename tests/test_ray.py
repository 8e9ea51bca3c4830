"""Ray scale-out on a local 2-CPU Ray instance: labels and study flights as Ray tasks.

Checks that the Ray runs give exactly the single-process results for the same seeds, whatever
the split into tasks; that a worker killed mid-run (``os._exit`` on a task's first attempt) is
retried and the run completes with nothing lost or duplicated; that a rerun resumes from the
shards on disk; and that the RLlib PPO example trains, exports and reloads in Rust.
Skipped only when Ray is not installed (``pip install 'quadgain[ray]'``; ``make test`` has it).
"""

from __future__ import annotations

import functools
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ray = pytest.importorskip("ray")
torch = pytest.importorskip("torch")

import faults  # noqa: E402
from conftest import closed_loop_windows  # noqa: E402
from quadgain import _core  # noqa: E402

from training import study  # noqa: E402
from training.cli import label as label_cli  # noqa: E402
from training.cli import study as study_cli  # noqa: E402
from training.data import dataset, labels  # noqa: E402
from training.distributed.shards import RayRun, ShardStoreMismatchError  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
#: a cheap oracle (as test_training.py): the defaults' structure with a smaller search
TINY_SETTINGS = {"population": 4, "iterations": 2, "elite": 2, "futures": 2, "horizon": 4}
#: max |Rust - PyTorch| of alpha (training/README.md: parity within 1e-5)
PARITY_TOL = 1e-5

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray instance with 2 CPUs for the module; shut down afterwards."""
    if ray.is_initialized():
        ray.shutdown()
    # workers import `training` as the driver does (installed, or the driver's working directory);
    # the tests' fault injection travels by value: the workers cannot import tests/
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(faults)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    yield ray
    ray.shutdown()


def crash_once(marker: pathlib.Path) -> functools.partial:
    """A ``RayRun.task_wrapper``: each task's first attempt kills its worker (``tests/faults.py``)."""
    return functools.partial(faults.CrashOnce, marker=marker)


def tiny_spec(duration_s: float = 1.5) -> dict:
    """The default distribution with short episodes."""
    spec = json.loads(_core.default_distribution())
    spec["duration_s"] = duration_s
    return spec


@pytest.fixture(scope="module")
def single_process_labels() -> dict[str, np.ndarray]:
    """The reference: 5 training episodes labelled in this process (2 Rust threads)."""
    return labels.generate("train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings=TINY_SETTINGS,
                          threads=2, progress=False)


def assert_same_dataset(a: dict, b: dict) -> None:
    """Same keys, dtypes and values (bit for bit), metadata included."""
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize(("per_task", "workers"), [(1, 2), (2, 1), (3, 2)])
def test_labels_equal_single_process(single_process_labels, tmp_path, per_task, workers) -> None:
    """Any split into tasks and any number of workers gives the single-process dataset."""
    run = RayRun(shards=tmp_path / "shards", per_task=per_task, workers=workers)
    got = labels.generate("train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings=TINY_SETTINGS,
                         progress=False, ray=run)
    assert_same_dataset(single_process_labels, got)
    assert run.stats.shards_computed == run.stats.shards_total == -(-5 // per_task)
    assert len(list((tmp_path / "shards").glob("*.npz"))) == run.stats.shards_total
    # the saved file loads and validates like any dataset
    dataset.load(dataset.save(tmp_path / "out.npz", got))


def test_labels_killed_worker_is_retried_and_rerun_resumes(single_process_labels, tmp_path) -> None:
    """Each task's first attempt kills its worker: Ray retries, nothing is lost or duplicated."""
    shards = tmp_path / "shards"
    run = RayRun(shards=shards, per_task=2, workers=2, task_wrapper=crash_once(tmp_path / "crashed"))
    got = labels.generate("train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings=TINY_SETTINGS,
                         progress=False, ray=run)
    assert (tmp_path / "crashed").exists(), "a worker was killed"
    assert_same_dataset(single_process_labels, got)
    assert sorted(got["ep_index"].tolist()) == [0, 1, 2, 3, 4], "every episode exactly once"
    assert run.stats.shards_computed == 3

    # a rerun computes only the missing shard (one deleted, as if the run had stopped there)
    files = sorted(shards.glob("*.npz"))
    files[1].unlink()
    rerun = RayRun(shards=shards, per_task=2)
    again = labels.generate("train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings=TINY_SETTINGS,
                           progress=False, ray=rerun)
    assert (rerun.stats.shards_skipped, rerun.stats.shards_computed) == (2, 1)
    assert_same_dataset(single_process_labels, again)

    # a corrupted shard is recomputed, not trusted
    files[0].write_bytes(b"not an npz")
    fixed = RayRun(shards=shards, per_task=2)
    assert_same_dataset(single_process_labels, labels.generate(
        "train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings=TINY_SETTINGS, progress=False, ray=fixed))
    assert fixed.stats.shards_computed == 1

    # shards of other settings are refused, naming the folder and the field
    with pytest.raises(ShardStoreMismatchError, match=r"run\.json: config: .*oracle"):
        labels.generate("train", [3, 0, 4, 1, 2], distribution=tiny_spec(), settings={**TINY_SETTINGS, "seed": 9},
                       progress=False, ray=RayRun(shards=shards, per_task=2))


def test_task_error_is_the_tasks_own_and_not_retried(tmp_path) -> None:
    """A bad setting fails the run at once with the core's ConfigError naming the field."""
    import quadgain

    with pytest.raises(quadgain.ConfigError, match="unknown field `populationx`"):
        labels.generate("train", [0, 1], distribution=tiny_spec(1.0), settings={"populationx": 3}, progress=False,
                       ray=RayRun(shards=tmp_path / "shards", per_task=1, max_retries=3))
    assert not list((tmp_path / "shards").glob("*.npz"))


def test_learner_labels_ship_the_regulator(tmp_path) -> None:
    """DAgger labels (behaviour ``learner``): the export travels as bytes, same dataset."""
    from training import export
    from training.model import ModelConfig, build_model

    reg = tmp_path / "reg"
    export.export(build_model(ModelConfig(), seed=1), reg)
    kw = {"distribution": tiny_spec(1.0), "settings": TINY_SETTINGS, "behaviour": "learner", "regulator": reg,
          "progress": False}
    reference = labels.generate("train", [0, 1], threads=1, **kw)
    got = labels.generate("train", [0, 1], ray=RayRun(shards=tmp_path / "shards", per_task=1), **kw)
    assert_same_dataset(reference, got)


def test_label_cli_ray(single_process_labels, tmp_path) -> None:
    """``label.py --ray`` writes the same arrays as the single-process CLI."""
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(tiny_spec()))
    common = ["--split", "train", "--episodes", "3,0,4,1,2", "--distribution", str(spec_path),
              "--settings", json.dumps(TINY_SETTINGS), "--no-progress"]
    assert label_cli.main([*common, "--out", str(tmp_path / "ray.npz"), "--ray", "--episodes-per-task", "2"]) == 0
    got = dataset.load(tmp_path / "ray.npz")
    for k in dataset.LABEL_ARRAYS:
        assert np.array_equal(got[k], single_process_labels[k]), k
    meta = dataset.metadata(got)
    assert meta["episodes"] == [3, 0, 4, 1, 2]
    assert sorted(pathlib.Path(f"{tmp_path / 'ray.npz'}.shards").glob("*.npz"))


def test_label_cli_connects_to_a_running_cluster(single_process_labels, tmp_path) -> None:
    """``label.py --ray ADDRESS`` from another process joins this module's Ray instance."""
    import sys

    address = ray.get_runtime_context().gcs_address
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(tiny_spec()))
    res = subprocess.run(
        [sys.executable, "-m", "training.cli.label", "--split", "train", "--episodes", "3,0,4,1,2",
         "--distribution", str(spec_path), "--settings", json.dumps(TINY_SETTINGS), "--no-progress",
         "--out", str(tmp_path / "joined.npz"), "--ray", address, "--episodes-per-task", "3"],
        cwd=ROOT, capture_output=True, text=True, timeout=240, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    got = dataset.load(tmp_path / "joined.npz")
    for k in dataset.LABEL_ARRAYS:
        assert np.array_equal(got[k], single_process_labels[k]), k


# --------------------------------------------------------------------------------- study flights

needs_study = pytest.mark.skipif(not hasattr(_core, "fly_study_jobs"), reason="quadgain._core has no study binding")


@pytest.fixture(scope="module")
def study_jobs() -> list[str]:
    """A handful of Monte Carlo and sweep flights of the quick study plan."""
    jobs = [j for j in study.plan(quick=True) if json.loads(j)["controller"] != "hybrid"]  # no regulator
    mc = [j for j in jobs if json.loads(j)["part"] == "monte_carlo"][:4]
    sweep = [j for j in jobs if json.loads(j)["part"] == "sweep"][:2]
    assert mc and sweep
    return mc + sweep


@needs_study
def test_study_rows_equal_single_process_and_survive_a_killed_worker(study_jobs, tmp_path) -> None:
    """Ray rows (one killed worker per task, retried) equal the single-process rows in job order."""
    reference = study.fly(study_jobs, threads=2)
    run = RayRun(shards=tmp_path / "shards", per_task=2, workers=2, task_wrapper=crash_once(tmp_path / "crashed"))
    rows = study.fly(study_jobs, ray=run, progress=False)
    assert (tmp_path / "crashed").exists()
    assert [study.comparable(r) for r in rows] == [study.comparable(r) for r in reference]
    assert [json.loads(r)["id"] for r in rows] == [study.job_id(j) for j in study_jobs], "each job once, in order"
    rerun = RayRun(shards=tmp_path / "shards", per_task=2)
    again = study.fly(study_jobs, ray=rerun, progress=False)
    assert rerun.stats.shards_computed == 0 and again == rows
    assert run.stats.bytes_in and run.stats.bytes_out


@needs_study
def test_study_cli_ray(tmp_path, capsys) -> None:
    """``study.py --ray`` writes the single-process report's rows, and a rerun resumes."""
    spec = {"controllers": ["cascade-pid", "mpc-pid"], "euroc": {"scenarios": ["MH_01_easy"], "seeds": 1},
            "sweep": {"intensities": [2.0], "seeds": 1}, "monte_carlo": {"flights": 2},
            "urban_canyon": {"scenario": "urban_canyon", "seeds": 1}, "step": {"scenario": "step", "seeds": 1}}
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    common = ["--spec", str(path), "--no-progress"]
    assert study_cli.main([*common, "--out", str(tmp_path / "one")]) == 0
    assert study_cli.main([*common, "--out", str(tmp_path / "ray"), "--ray", "--flights-per-task", "5"]) == 0
    capsys.readouterr()
    read = lambda d: [study.comparable(r) for r in (tmp_path / d / "rows.jsonl").read_text().splitlines()]  # noqa: E731
    assert read("ray") == read("one") and len(read("one")) == 12
    assert (tmp_path / "ray" / "rows.json").exists() and sorted((tmp_path / "ray" / "shards").glob("*.json"))
    assert study_cli.main([*common, "--out", str(tmp_path / "ray"), "--ray", "--flights-per-task", "5"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (summary["ray"]["shards_skipped"], summary["ray"]["shards_computed"]) == (3, 0)


# ---------------------------------------------------------------------------------------- RLlib


def test_rllib_ppo_trains_exports_and_flies_in_rust(tmp_path, quadgain_binary) -> None:
    """A few hundred PPO steps on 2 env runners; the export equals the torch actor in Rust."""
    from quadgain import load_regulator

    from training import export
    from training.distributed import rllib_ppo
    from training.rl.hyperparams import DEFAULT_HYPERPARAMS, load_hyperparams, parse_override

    hp = load_hyperparams(DEFAULT_HYPERPARAMS, "quadgain/Track-v0", parse_override(
        ["n_envs:2", "n_steps:96", "batch_size:64", "n_epochs:1", "env_kwargs:{max_episode_steps: 48}"]))
    out = tmp_path / "rllib"
    summary = rllib_ppo.train(out, "quadgain/Track-v0", hp, iterations=1, env_runners=2, seed=3)
    assert summary["progress"][0]["env_steps"] >= 192
    regulator = load_regulator(out / "regulator")
    reloaded = export.load(out / "regulator")
    env = rllib_ppo.make_env({"env_id": "quadgain/Track-v0", "env_kwargs": {"perturbation": 0.25}})
    batch = torch.from_numpy(closed_loop_windows(env, regulator))
    module = rllib_ppo.GainTransformerRLModule(observation_space=env.observation_space,
                                               action_space=env.action_space, model_config=hp["policy_kwargs"])
    env.close()
    with torch.no_grad():
        actor = reloaded(batch).numpy()
        # the RLModule's greedy action (Gaussian mean) is the GainTransformer's output
        module.body.policy_net.load_state_dict(reloaded.state_dict())
        mean = module.forward_inference({"obs": batch})["action_dist_inputs"][:, :12].numpy()
    assert np.array_equal(mean, actor)
    assert np.max(np.abs(regulator(batch.numpy()) - actor)) <= PARITY_TOL
    assert np.max(np.abs(actor)) > 0  # a real network, not zeros
    res = subprocess.run(
        [str(quadgain_binary), "fly", "--controller", "hybrid", "--regulator", str(out / "regulator"),
         "--scenario", "V1_02_medium", "--seed", "5", "--duration", "2", "--json"],
        cwd=ROOT, check=True, capture_output=True, text=True, env={**os.environ, "NO_COLOR": "1"},
    )
    assert json.loads(res.stdout)["success"] is True
