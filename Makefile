# quadgain: the two contract targets are `make demo` and `make test`.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
BIN := target/release/quadgain
export VIRTUAL_ENV := $(abspath $(VENV))
# one thread per torch process on these small machines
export OMP_NUM_THREADS ?= 1

.PHONY: demo test install build build-py build-bin test-rs test-py bench clean

$(PY):
	python3 -m venv $(VENV)

# Python dependencies (the lists live in pyproject.toml); re-run when it changes.
$(VENV)/.deps: pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "maturin>=1.5,<2"
	$(PY) -c 'import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	  print("\n".join(p["dependencies"] + p["optional-dependencies"]["train"] + p["optional-dependencies"]["dev"]))' > $(VENV)/requirements.txt
	$(PY) -m pip install -q -r $(VENV)/requirements.txt
	touch $@

install: $(VENV)/.deps

build-py: install
	$(VENV)/bin/maturin develop --release --quiet

build-bin:
	cargo build --release -p quadgain-deploy

build: build-py build-bin

test-rs:
	cargo test --workspace

test-py: build-py
	$(PY) -m pytest -q

test: build test-rs test-py

# The main job on built-in defaults: every controller on the five EuRoC scenarios, 5 seeds
# each, as the paper's comparison table (means per scenario, summary ratios vs the paper).
demo: build
	$(BIN) scenario list
	$(BIN) compare --scenarios euroc --controllers all --seeds 5 --markdown

bench: build
	$(PY) benchmarks/run.py --all --json

clean:
	cargo clean
	rm -rf $(VENV)
