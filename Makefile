# Two-command quickstart: `make demo` and `make test` each set up .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test docs bench bench-env train-ppo clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(PY) -m stt_env demo

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest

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

# the learned baseline (docs/learned.md): PPO on the three built-ins (the shipped weights), the
# shield-in-the-loop runs and the shaped-reward comparison, then the figure; each run 2 M env steps
# (5-30 min on 2 cores, depending on load); torch is pinned to the CPU wheel (no CUDA download)
RESULTS_PPO := benchmarks/results/ppo
train-ppo: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0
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
	rm -rf $(VENV) build site *.egg-info
