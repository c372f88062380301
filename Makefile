# Two-command quickstart: `make demo` and `make test` each set up .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# The RL-library recipes live in their own venv, so that .venv (make test) stays light.
RL_VENV := .venv-rl
RL_PY := $(RL_VENV)/bin/python
RL_STAMP := $(RL_VENV)/.installed
# installed before the rl extra so that pip keeps this build (a CPU wheel where one is on the pip path)
TORCH := torch==2.13.0

.PHONY: demo test lint test-rl docs bench bench-env bench-vmas train-ppo clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(PY) -m stt_env demo

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest

$(RL_STAMP): pyproject.toml
	test -x $(RL_PY) || $(PYTHON) -m venv $(RL_VENV)
	$(RL_PY) -m pip install --quiet --upgrade pip
	$(RL_PY) -m pip install --quiet '$(TORCH)'
	$(RL_PY) -m pip install --quiet '$(TORCH)' -e '.[test,rl]'
	touch $(RL_STAMP)

# SB3 + SuperSuit, TorchRL and RLlib recipes (examples/rl_*.py), each trained for a short budget
test-rl: $(RL_STAMP)
	MPLBACKEND=Agg $(RL_PY) -m pytest -m rl tests/test_rl_recipes.py

# the docs site: generated tables checked against the code, then a strict MkDocs build into site/
docs: $(STAMP)
	$(PY) -m pip install --quiet -e '.[docs]'
	$(PY) docs/gen_tables.py --check
	$(PY) -m mkdocs build --strict -d site

bench: $(STAMP)
	$(PY) benchmarks/synthesis.py
	$(PY) benchmarks/env_speed.py

bench-env: $(STAMP)
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) benchmarks/env_speed.py

# the same table with VMAS (torch, CPU build) in its own venv, so .venv stays light
BENCH_VENV := .venv-bench
bench-vmas:
	test -x $(BENCH_VENV)/bin/python || $(PYTHON) -m venv $(BENCH_VENV)
	$(BENCH_VENV)/bin/python -m pip install --quiet '$(TORCH)'
	$(BENCH_VENV)/bin/python -m pip install --quiet -e '.[bench]' 'vmas>=1.5'
	$(BENCH_VENV)/bin/python benchmarks/env_speed.py

# the learned baseline (docs/learned.md): PPO on the three built-ins (the shipped weights), the
# shield-in-the-loop runs and the shaped-reward comparison, then the figure; each run 2 M env steps
# (5-30 min on 2 cores, depending on load); torch is pinned to the CPU wheel (no CUDA download)
RESULTS_PPO := benchmarks/results/ppo
train-ppo: $(STAMP)
	$(PY) -m pip install --quiet '$(TORCH)'
	$(PY) benchmarks/train_ppo.py --scenario omni4
	$(PY) benchmarks/train_ppo.py --scenario omni4_dynamic
	$(PY) benchmarks/train_ppo.py --scenario drone4
	$(PY) benchmarks/train_ppo.py --scenario omni4 --reward shaped --out $(RESULTS_PPO)/ppo_omni4_shaped.npz
	$(PY) benchmarks/train_ppo.py --scenario omni4 --shield --out $(RESULTS_PPO)/ppo_omni4_shield.npz
	for s in omni4 omni4_dynamic drone4; do \
	  $(PY) benchmarks/train_ppo.py --scenario $$s --shield --intervention-penalty 0.002 \
	    --out $(RESULTS_PPO)/ppo_$${s}_shield_pen.npz || exit 1; done
	MPLBACKEND=Agg $(PY) benchmarks/plot_ppo.py

clean:
	rm -rf $(VENV) $(RL_VENV) $(BENCH_VENV) build site *.egg-info

# ruff (configured in pyproject.toml): the lint rules and the formatter's check; CI runs it
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
