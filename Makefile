# Two commands set everything up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
TORCH := torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: demo test lint format type docs bench courses experiments clean

# torch first, pinned: a bare `torch` requirement with nothing installed pulls a multi-GB CUDA build.
$(VENV)/.base: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet $(TORCH)
	touch $@

$(VENV)/.demo: $(VENV)/.base
	$(PIP) install --quiet -e ".[plots,video]"
	touch $@

$(VENV)/.dev: $(VENV)/.base
	$(PIP) install --quiet -e ".[dev,plots,zoo,video,hub,ray]"
	touch $@

$(VENV)/.docs: $(VENV)/.base
	$(PIP) install --quiet -e ".[docs]"
	touch $@

demo: $(VENV)/.demo
	$(PY) -m sb3_skilltree demo

courses: $(VENV)/.demo
	$(PY) -m sb3_skilltree courses --out docs/img

# The paper's four experiments and steps_tall at their default budgets (about 4 hours on 2 cores; docs/results.md).
experiments: $(VENV)/.demo
	for name in walk slope jump steps steps_tall; do $(PY) -m sb3_skilltree.experiments $$name || exit 1; done

test: $(VENV)/.dev
	$(PY) -m pytest -q

lint: $(VENV)/.dev
	$(VENV)/bin/ruff check sb3_skilltree tests benchmarks examples
	$(VENV)/bin/ruff format --check sb3_skilltree tests benchmarks examples

format: $(VENV)/.dev
	$(VENV)/bin/ruff format sb3_skilltree tests benchmarks examples
	$(VENV)/bin/ruff check --fix sb3_skilltree tests benchmarks examples

type: $(VENV)/.dev
	$(VENV)/bin/mypy sb3_skilltree

# The API reference from the docstrings (docs/api), warnings as errors: docs/_build/html/index.html.
docs: $(VENV)/.docs
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs/api docs/_build/html

bench: $(VENV)/.dev
	$(PY) benchmarks/env_speed.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache demo_out docs/_build
