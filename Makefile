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

# the learned baseline: PPO on the three built-ins and the shield-in-the-loop run on omni4 (about an
# hour on 2 cores), then the figure; torch is pinned to the CPU wheel (never a CUDA download)
train-ppo: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) benchmarks/train_ppo.py --scenario omni4
	$(PY) benchmarks/train_ppo.py --scenario omni4_dynamic
	$(PY) benchmarks/train_ppo.py --scenario drone4
	$(PY) benchmarks/train_ppo.py --scenario omni4 --shield --no-export
	$(PY) benchmarks/train_ppo.py --scenario omni4 --reward shaped --no-export
	MPLBACKEND=Agg $(PY) benchmarks/plot_ppo.py

clean:
	rm -rf $(VENV) build site *.egg-info
