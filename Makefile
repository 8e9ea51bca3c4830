# quadgain: the two contract targets are `make demo` and `make test`.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
BIN := target/release/quadgain
export VIRTUAL_ENV := $(abspath $(VENV))
# one thread per torch process on these small machines
export OMP_NUM_THREADS ?= 1

.PHONY: demo test install install-demo build build-py build-bin test-rs test-py test-zoo bench bench-peers regulator clean

$(PY):
	python3 -m venv $(VENV)

# Python dependencies (the lists live in pyproject.toml); re-run when it changes. --no-compile:
# modules are byte-compiled when first imported instead of all at install (the full stack from a
# warm cache: 59 s instead of 96 s, first import of torch + SB3 + Ray 5.4 s instead of 2.5 s;
# benchmarks/RESULTS.md, issue 22).
PIP_INSTALL := $(PY) -m pip install -q --no-compile
$(VENV)/.deps: pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PIP_INSTALL) "maturin>=1.5,<2"
	$(PY) -c 'import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	  print("\n".join(p["dependencies"] + p["optional-dependencies"]["train"] + p["optional-dependencies"]["dev"] + p["optional-dependencies"]["figures"] + p["optional-dependencies"]["ray"]))' > $(VENV)/requirements.txt
	$(PIP_INSTALL) -r $(VENV)/requirements.txt
	touch $@

# What `make demo` needs: the figures extra only (numpy, matplotlib; no torch, no SB3).
$(VENV)/.deps-demo: pyproject.toml | $(PY)
	$(PY) -c 'import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	  print("\n".join(p["optional-dependencies"]["figures"]))' > $(VENV)/requirements-demo.txt
	$(PIP_INSTALL) -r $(VENV)/requirements-demo.txt
	touch $@

install-demo: $(VENV)/.deps-demo

install: $(VENV)/.deps

build-py: install
	$(VENV)/bin/maturin develop --release --quiet

# (without make's jobserver, which `make demo`'s side-by-side `-j2` would otherwise hand to
# cargo: cargo then uses every core)
build-bin:
	env -u MAKEFLAGS -u MFLAGS cargo build --release -p quadgain-deploy

build: build-py build-bin

# --release: the tests share the dependencies' artifacts with the binary and the extension
# (one optimised build: the release profile of Cargo.toml, one feature set by rust/unify), and
# the closed-loop tests fly at full speed.
test-rs:
	cargo test --release --workspace

# Two pytest-xdist workers, one test file each at a time (module fixtures built once; the Ray
# tests' local instance stays one). PYTEST_JOBS=0 runs in one process.
PYTEST_JOBS ?= 2
test-py: build-py
	$(PY) -m pytest -q -n $(PYTEST_JOBS) --dist loadfile

test: build test-rs test-py

# The stock RL Zoo path (tests/test_rl_zoo.py), which `make test` skips: its `zoo` extra (rl_zoo3,
# about 300 MB) is installed into the venv first.
test-zoo: build-py
	$(PY) -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["zoo"]))' > $(VENV)/requirements-zoo.txt
	$(PIP_INSTALL) -r $(VENV)/requirements-zoo.txt
	$(PY) -m pytest -q tests/test_rl_zoo.py

# The main job on built-in defaults: the paper's whole study (`quadgain evaluate`: every
# controller on the five EuRoC scenarios, the intensity sweep, the +-25 % Monte Carlo, the urban
# canyon and the step), its tables and its figures. Installs only numpy + matplotlib (the
# figures run from the checkout, `python -m training.figures`: quadgain itself is not installed).
# `make demo DEMO_FLAGS=--quick` runs the small preset, `DEMO_FLAGS=--full` issue 18's full one
# (about 30 CPU-minutes of flights); OUT picks the folder. pareto.png is drawn from the
# committed effort-weight sweep (tuned/pareto.json, `quadgain tune --pareto`), never re-run here.
OUT ?= out
DEMO_FLAGS ?=
# The small venv and the release build are independent: made side by side (pip's unpacking
# fills the build's single-crate stretches, where one core idles).
demo:
	$(MAKE) --no-print-directory -j2 install-demo build-bin
	$(BIN) evaluate --out $(OUT) $(DEMO_FLAGS)
	$(PY) -m training.figures $(OUT) > /dev/null
	@echo "tables:  $(OUT)/summary.md $(OUT)/report.md (rows: $(OUT)/rows.json)"
	@echo "figures: $(OUT)/figures/ ($$(ls $(OUT)/figures | tr '\n' ' '))"

# The shipped regulator (tuned/regulator.*), end to end on 2 cores: oracle labels, imitation
# (the shipped network), PPO initialised from it (evaluated beside it, not shipped), evaluation
# on the test split beside the oracle and on nominal EuRoC; then the binary and the extension
# are rebuilt to embed it. Stages resume from runs/regulator (delete it to start afresh).
# Commands, seeds, budget, wall times and the evaluation go to the manifest's "provenance".
regulator: build
	$(VENV)/bin/quadgain-make-regulator --out runs/regulator --ppo-from-imitation --distill 32,3,4,128 --install tuned
	cargo build --release -p quadgain-deploy
	$(VENV)/bin/maturin develop --release --quiet

# Benchmarks measure the `perf` profile (fat LTO; Cargo.toml): the binary is built by
# benchmarks/common.py, the extension here. `make build` afterwards restores the release one.
bench: install
	$(VENV)/bin/maturin develop --profile perf --quiet
	$(PY) benchmarks/run.py --all --json

# The peers that `benchmarks/run.py env` runs side by side, each in its own virtualenv and driven
# through a subprocess: PyFlyt pins numpy<2 (it would downgrade the project venv's numpy), and
# RotorPy's learning env and Dryden wind need torch, then stable-baselines3, torchdiffeq and roma
# (--no-deps, so they cannot re-resolve the torch/gymnasium already in). PyPI's Linux torch is a
# CUDA build that runs on the CPU: .venv-rotorpy is about 6 GB, .venv-pyflyt about 0.8 GB.
PEER_PYTHON ?= python3
VENV_PYFLYT ?= .venv-pyflyt
VENV_ROTORPY ?= .venv-rotorpy

$(VENV_PYFLYT)/.deps:
	$(PEER_PYTHON) -m venv $(VENV_PYFLYT)
	$(VENV_PYFLYT)/bin/python -m pip install -q --upgrade pip
	$(VENV_PYFLYT)/bin/python -m pip install -q "pyflyt==0.29.0"
	$(VENV_PYFLYT)/bin/python -c 'import PyFlyt.gym_envs, numpy; print("pyflyt ok, numpy", numpy.__version__)'
	touch $@

$(VENV_ROTORPY)/.deps:
	$(PEER_PYTHON) -m venv $(VENV_ROTORPY)
	$(VENV_ROTORPY)/bin/python -m pip install -q --upgrade pip
	$(VENV_ROTORPY)/bin/python -m pip install -q "rotorpy==3.0.0" torch
	$(VENV_ROTORPY)/bin/python -m pip install -q --no-deps stable-baselines3 torchdiffeq roma
	$(VENV_ROTORPY)/bin/python -c 'from rotorpy.learning.quadrotor_environments import make_default_vec_env; print("rotorpy ok")'
	touch $@

bench-peers: $(VENV_PYFLYT)/.deps $(VENV_ROTORPY)/.deps

clean:
	cargo clean
	rm -rf $(VENV)
