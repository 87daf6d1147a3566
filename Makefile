# One-command entry points. Every target sets up what it needs (idempotently) first.
#   make train   set up, then train the multimodal Dreamer (python -m dreamer.train)
#   make test    set up, then run every test (cargo test --workspace + pytest)
#   make bench   set up, then run the simulator and agent benchmarks
#   make lint    cargo fmt --check, cargo clippy -D warnings, ruff
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
UV ?= $(shell command -v uv 2>/dev/null || echo "$(HOME)/.local/bin/uv")
# Extra arguments for the training job, e.g. make train ARGS="--agent lidar --steps 100000".
ARGS ?=

.PHONY: setup train test test-rust test-python bench lint clean

$(UV):
	python3 -m pip install --user --quiet --disable-pip-version-check uv

# The virtualenv with every Python dependency (uv links them from its cache: fast after the first time).
$(VENV)/.deps: pyproject.toml | $(UV)
	test -x $(PY) || $(UV) venv --quiet --python python3 $(VENV)
	$(UV) pip install --quiet --python $(PY) -r pyproject.toml --extra train --extra dev --extra sweep
	touch $@

setup: $(VENV)/.deps
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH maturin develop --release --quiet

train: setup
	$(PY) -m dreamer.train $(ARGS)

test-rust:
	cargo test --workspace --quiet

test-python: setup
	$(PY) -m pytest -q

test: setup test-rust test-python

bench: setup
	cargo bench -p racesim
	$(PY) -m racesim.bench
	$(PY) -m dreamer.bench

lint: $(VENV)/.deps
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests
	$(VENV)/bin/ruff format --check python tests

clean:
	rm -rf $(VENV) target
