"""The shipped regulator and what flies it.

- ``load_regulator()`` with no argument loads the regulator embedded in the extension, the
  same one the binary's ``hybrid`` flies by default; its manifest records how it was made.
- ``quadgain-make-regulator`` (``make regulator``) runs end to end on the smoke budget,
  records its provenance and resumes without redoing a stage.
- The env can draw its episodes from a split of the training distribution (PPO's training
  and held-out envs), each episode being the distribution's episode of the drawn index.
"""

from __future__ import annotations

import json
import pathlib
import subprocess

import numpy as np
import pytest

import quadgain
from quadgain import _core
from quadgain.env import QuadgainEnv
from quadgain.exceptions import ConfigError

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_load_regulator_without_argument_is_the_shipped_one() -> None:
    reg = quadgain.load_regulator()
    assert reg.shipped and reg.manifest_path is None and reg.weights_path is None
    assert reg.window == 16 and reg.features == 20 and len(reg.output_names) == 12
    prov = reg.provenance
    assert prov is not None, "the shipped manifest records its provenance"
    for key in ("command", "git_rev", "seeds", "budget", "evaluation", "stages"):
        assert key in prov, key
    # made by `make regulator`; before the training package had entry points it ran as a script
    assert prov["command"].startswith(("quadgain-make-regulator", "python training/make_regulator.py"))
    assert prov["evaluation"]["test"]["behaviours"]["shipped"]["crashes"] == 0
    alpha = reg(np.zeros((4, reg.window, reg.features), dtype=np.float32))
    assert alpha.shape == (4, 12) and np.all(np.abs(alpha) < 1)
    assert "shipped" in repr(reg)


def test_the_binary_flies_the_shipped_regulator_by_default(quadgain_binary) -> None:
    def fly(*extra: str) -> dict:
        out = subprocess.run(
            [str(quadgain_binary), "fly", "--scenario", "V1_02_medium", "--duration", "3", "--controller", "hybrid",
             "--json", *extra], capture_output=True, text=True, check=True).stdout
        return json.loads(out)

    row = fly()
    assert row["regulator"] == "shipped" and row["success"]
    # the same flight in the env, with the shipped regulator through the Rust forward pass
    env = QuadgainEnv(scenario="V1_02_medium")
    reg = quadgain.load_regulator()
    obs, _ = env.reset(seed=row["seed"])
    sq, n = 0.0, 0
    for _ in range(60):
        obs, _, term, trunc, info = env.step(reg(obs))
        sq += info["position_error_m"] ** 2
        n += 1
        if term or trunc:
            break
    assert n == 60
    assert np.isfinite(sq)


def test_distribution_env_draws_the_episodes_of_a_split() -> None:
    spec = json.loads(_core.default_distribution())
    held_out = {p["name"] for split in ("validation", "test") for p in spec[split]["paths"] if p["kind"] == "euroc"}
    env = QuadgainEnv(distribution="train")
    names, indices = set(), set()
    for seed in range(8):
        _, info = env.reset(seed=seed)
        names.add(info["scenario"])
        indices.add(info["distribution_episode"])
        assert spec["train"]["seeds"][0] + info["distribution_episode"] < spec["train"]["seeds"][1]
        _, _, _, _, step_info = env.step(np.zeros(12, dtype=np.float32))
        assert np.isfinite(step_info["position_error_m"])
    assert not names & held_out, names
    assert len(names) > 1 and len(indices) == 8
    # the same seed gives the same episode
    a, b = QuadgainEnv(distribution="train"), QuadgainEnv(distribution="train")
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(5):
        ra = a.step(np.full(12, 0.1, dtype=np.float32))
        rb = b.step(np.full(12, 0.1, dtype=np.float32))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"distribution": "train", "perturbation": 0.25}, "perturbation"),
        ({"distribution": "train", "wind_scale": (0.5, 4.0)}, "wind_scale"),
        ({"distribution": "train", "scenarios": ["V1_02_medium"]}, "scenarios and distribution"),
        ({"distribution": "bogus"}, "bogus"),
        ({"distribution": 3}, "distribution must be"),
    ],
)
def test_distribution_conflicts_are_named(kwargs, match) -> None:
    with pytest.raises(ConfigError, match=match):
        QuadgainEnv(**kwargs)


def test_vector_env_distribution() -> None:
    from quadgain.vector import QuadgainVectorEnv

    envs = QuadgainVectorEnv(num_envs=3, distribution="validation", max_episode_steps=4)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 16, 20)
    reg = quadgain.load_regulator()
    for _ in range(4):
        obs, rew, term, trunc, info = envs.step(reg(obs).astype(np.float32))  # one batched forward for 3 envs
        assert np.all(np.isfinite(rew))


def test_make_regulator_pipeline_quick(tmp_path) -> None:
    """``make regulator``'s pipeline on the smoke budget, with ``--distill`` as the Makefile runs
    it: every stage, the install, provenance (the distillation's own records:
    tests/test_distill.py)."""
    pytest.importorskip("torch")
    import sys

    root = tmp_path / "run"
    command = [sys.executable, "-m", "training.cli.make_regulator", "--quick", "--out", str(root), "--install",
               str(tmp_path / "inst"), "--distill", "16,1,2,32", "--no-progress"]
    subprocess.run(command, check=True, capture_output=True, text=True, cwd=ROOT)
    stages = json.loads((root / "stages.json").read_text())
    # selection (validation, nominal) of the teachers, then the students', before the test split,
    # which is flown once, last
    assert list(stages) == ["labels_train", "labels_val", "imitation_s0", "imitation_s1", "evaluate_validation",
                            "evaluate_nominal", "distill_data", "distilled_s0", "distilled_s1",
                            "evaluate_validation_distilled", "evaluate_nominal_distilled", "evaluate_test",
                            "evaluate_nominal_test"]
    # the seeds trained side by side, counted once in the pipeline's wall time
    assert stages["imitation_s0"]["beside"] == ["imitation_s1"]
    reg = quadgain.load_regulator(tmp_path / "inst" / "regulator.json")
    prov = reg.provenance
    assert prov["command"].startswith("quadgain-make-regulator --quick")
    assert stages["imitation_s1"]["command"].startswith("python -m training.cli.imitate --train ")
    assert "--seed 1 " in stages["imitation_s1"]["command"]
    choice = json.loads((root / "selection.json").read_text())
    assert choice["chosen"] in ("imitation_s0", "imitation_s1") and prov["choice"] == choice
    assert set(prov["evaluation"]) == {"validation", "nominal", "validation_distilled", "nominal_distilled",
                                       "test", "nominal_test"}
    # selection flies every seed without the oracle; the test split the shipped one, every other
    # candidate and the oracle
    assert set(prov["evaluation"]["validation"]["behaviours"]) == {"imitation_s0", "imitation_s1"}
    student = json.loads((root / "selection_distilled.json").read_text())
    shipped = student["chosen"] if student["ships"] else choice["chosen"]
    everyone = {"imitation_s0", "imitation_s1", "distilled_s0", "distilled_s1"}
    assert set(prov["evaluation"]["test"]["behaviours"]) == {"oracle", "shipped"} | everyone - {shipped}
    assert prov["over_seeds"]["test"]["mean_ratio"]["n"] == 2
    # the test flights: recorded with their commands and count, from the retired indices on
    assert prov["test"]["flights"] == 2 * 6 + 1 * 5, prov["test"]
    assert prov["test"]["episodes"]["test"] == [1032, 1033]
    assert all("--final-test" in c for c in prov["test"]["commands"])
    assert set(prov["labels"]["content_sha256"]) == {"train_1x.npz", "val.npz"}
    assert "within_1pct" in prov["evaluation"]["nominal"]["behaviours"][choice["chosen"]]
    assert "within_1pct" in prov["evaluation"]["nominal_test"]["behaviours"]["shipped"]
    # every candidate flew in the deployment box: bounded copies beside the untouched exports,
    # and the installed manifest carries the same bounds
    from training import distill
    from training.cli.make_regulator import OUTPUT_BOUNDS

    installed = json.loads((tmp_path / "inst" / "regulator.json").read_text())
    assert installed["output_bounds"] == OUTPUT_BOUNDS == prov["output_bounds"]
    for name, stage in (("imitation_s0", "evaluate_validation"), ("imitation_s1", "evaluate_validation"),
                        ("distilled_s0", "evaluate_validation_distilled"),
                        ("distilled_s1", "evaluate_validation_distilled")):
        assert "output_bounds" not in json.loads((root / name / "model.json").read_text())
        copy = json.loads((root / "deployed" / name / "model.json").read_text())
        assert copy["output_bounds"] == OUTPUT_BOUNDS
        assert (root / "deployed" / name / "model.safetensors").read_bytes() == (root / name / "model.safetensors").read_bytes()
        assert f"{name}=" + str(root / "deployed" / name) in stages[stage]["command"]
    # --distill: the chosen seed (in its box) is the teacher, one student per seed, two at a
    # time, the same rule among the students; one ships only when it is eligible (on the smoke
    # budget none is, so the teacher is installed)
    assert f"--teacher {root / 'deployed' / choice['chosen']}" in stages["distill_data"]["command"]
    assert stages["distilled_s0"]["beside"] == ["distilled_s1"]
    assert student["teacher"] == choice["chosen"] and student["ships"] == bool(student["eligible"])
    assert prov["distilled_choice"] == student and prov["distill_size"] == "16,1,2,32"
    assert not student["ships"] and not student["eligible"]
    assert prov["shipped"].startswith("imitation seed") and installed["architecture"]["d_model"] == 64
    assert prov["seeds"]["distill"]["teacher"]["manifest_sha256"] == distill.teacher_digest(root / "deployed" / choice["chosen"])
    assert [p["name"] for p in prov["seeds"]["distill"]["parts"]] == [p.name for p in distill.PARTS["quick"]]
    windows = np.random.default_rng(0).normal(size=(64, 16, 20)).astype(np.float32)
    alpha = reg(windows)
    lo, hi = np.array(OUTPUT_BOUNDS["lo"]), np.array(OUTPUT_BOUNDS["hi"])
    assert np.all(alpha >= lo) and np.all(alpha <= hi)
    parallel = sum(max(stages[f"{k}_s0"]["wall_s"], stages[f"{k}_s1"]["wall_s"]) for k in ("imitation", "distilled"))
    serial = sum(s["wall_s"] for n, s in stages.items() if not n.startswith(("imitation", "distilled")))
    assert prov["wall_s"] == pytest.approx(serial + parallel, abs=0.2)
    # a rerun skips every stage and installs the same weights
    before = (tmp_path / "inst" / "regulator.safetensors").read_bytes()
    out = subprocess.run(command, check=True, capture_output=True, text=True, cwd=ROOT).stdout
    assert out.count("skipped") == 13
    # a stage's output is reused only for the command that made it: another student size is refused
    other = subprocess.run([*command[:-2], "16,1,2,64", "--no-progress"], capture_output=True, text=True, cwd=ROOT)
    assert other.returncode != 0 and "stage distilled_s0 was run as" in other.stderr
    assert (tmp_path / "inst" / "regulator.safetensors").read_bytes() == before
