# One command each: `make demo` and `make test` build the virtual environment first when needed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-stamp
export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg

RAY_VENV := .venv-ray
RAY_STAMP := $(RAY_VENV)/.setup-stamp

BENCH_VENV := .venv-bench
BENCH_STAMP := $(BENCH_VENV)/.setup-stamp

MARL_VENV := .venv-marl
MARL_STAMP := $(MARL_VENV)/.setup-stamp

.PHONY: setup setup-ray setup-bench setup-marl test test-ray test-marl test-all demo lint format \
	bench bench-ray bench-vector learned clean check-behaviour

# A virtual environment $(1) with the dev extra and the extra $(2) if given, re-made when
# pyproject.toml changes. torch goes in first, pinned to the CPU build that is on disk here, so
# that nothing an extra pulls can replace it.
comma := ,
define make-venv
	$(PYTHON) -m venv $(1)
	$(1)/bin/pip install --quiet --upgrade pip
	$(1)/bin/pip install --quiet torch==2.13.0
	$(1)/bin/pip install --quiet -e '.[dev$(if $(2),$(comma)$(2))]'
	touch $(1)/.setup-stamp
endef

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(call make-venv,$(VENV))

test: setup
	$(PY) -m pytest -q

# The same suite in a second environment with the ray extra (Ray, RLlib; gymnasium as RLlib pins
# it), where the Ray and RLlib tests run instead of being skipped.
setup-ray: $(RAY_STAMP)

$(RAY_STAMP): pyproject.toml
	$(call make-venv,$(RAY_VENV),ray)

test-ray: setup-ray
	$(RAY_VENV)/bin/python -m pytest -q

# A third environment with the marl extra (TorchRL, BenchMARL, Minari), where the TorchRL,
# BenchMARL and Minari tests run instead of being skipped.
setup-marl: $(MARL_STAMP)

$(MARL_STAMP): pyproject.toml
	$(call make-venv,$(MARL_VENV),marl)

# Only the tests that need the extra: the rest of the suite is the base install's.
MARL_TESTS := tests/envs/test_torchrl.py tests/baselines/test_benchmarl.py \
	tests/train/test_export_minari.py

test-marl: setup-marl
	$(MARL_VENV)/bin/python -m pytest -q $(MARL_TESTS)

test-all: setup
	$(PY) -m pytest -q -m ""

demo: setup
	$(PY) -m train demo --out runs/demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

format: setup
	$(VENV)/bin/ruff format .

bench: setup
	$(PY) benchmarks/bench_env.py
	$(PY) benchmarks/bench_nmpfc.py
	$(PY) benchmarks/bench_policy.py

# SHA-256 of what the env, the experts and a student return, against the stored digests
# (benchmarks/behaviour_digests.json: v3, the current env; _v2.json and _v1.json: kept for replay).
check-behaviour: setup
	$(PY) benchmarks/behaviour_digests.py --check
	$(PY) benchmarks/behaviour_digests.py --check --env-version 2
	$(PY) benchmarks/behaviour_digests.py --check --env-version 1

# Expert-data collection throughput, local and on Ray with 1 and 2 workers.
bench-ray: setup-ray
	$(RAY_VENV)/bin/python benchmarks/bench_ray.py

# Batched-env throughput beside VMAS navigation, in a third environment with the bench extra.
setup-bench: $(BENCH_STAMP)

$(BENCH_STAMP): pyproject.toml
	$(call make-venv,$(BENCH_VENV),bench)

bench-vector: setup-bench
	$(BENCH_VENV)/bin/python benchmarks/bench_vector.py

# The learned-policy benchmark table of the README (hours on two cores; resumable).
learned: setup
	PY=$(PY) bash benchmarks/learned_policies.sh

clean:
	rm -rf $(VENV) $(RAY_VENV) $(BENCH_VENV) $(MARL_VENV) runs .pytest_cache .mypy_cache .ruff_cache .hypothesis
