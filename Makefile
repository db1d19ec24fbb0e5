# `make demo` and `make test` each create .venv, install the package and run.
PYTHON ?= python3
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench install clean wheel-check browser docs lint

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

install: $(STAMP)

# Tac-Man on the drawer: result JSON (last line), time series, Meshcat replay, plot.
demo: $(STAMP)
	mkdir -p results
	$(BIN)/tacman-drake run drawer --json --log results/drawer.npz --html results/drawer.html \
		| tee results/drawer.json
	MPLBACKEND=Agg $(BIN)/python analysis/plot_episode.py results/drawer.npz -o results/drawer.png
	@echo "results/: drawer.json drawer.npz drawer.html drawer.png"

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

# The wheel, installed with its dependencies into a fresh venv outside the source tree, run from a
# temporary folder: the scenarios listed and a 1 s episode (exit 1: the drawer is not open yet).
# tests/wheel_check.py (standard library only) parses the episode's JSON record, the last line of
# its stdout: it fails on no record (a traceback also exits 1), an error record, sim_time_s <= 0,
# an unknown termination, or an exit status other than 0/1 or at odds with the record's success.
WHEEL_DIR := build/wheel-check
wheel-check: $(STAMP)
	rm -rf $(WHEEL_DIR) && mkdir -p $(WHEEL_DIR)
	$(BIN)/pip wheel --quiet --no-deps --no-build-isolation -w $(WHEEL_DIR) .
	$(PYTHON) -m venv $(WHEEL_DIR)/venv
	$(WHEEL_DIR)/venv/bin/pip install --quiet $(WHEEL_DIR)/tacman_drake-*.whl
	cd "$$(mktemp -d)" && $(CURDIR)/$(WHEEL_DIR)/venv/bin/tacman-drake scenarios | tail -3 && \
		$(PYTHON) $(CURDIR)/tests/wheel_check.py --scenario drawer --method tacman -- \
		  $(CURDIR)/$(WHEEL_DIR)/venv/bin/tacman-drake run drawer --simulation_time 1 --quiet --json
	@echo "wheel-check: the installed wheel runs outside the source tree"

# Debian's Chromium for the replay's browser test (tests/test_replay.py); needs root (CI runs as
# root). Installs nothing when /usr/bin/chromium is already there.
browser:
	@if [ -x /usr/bin/chromium ]; then echo "browser: $$(/usr/bin/chromium --version)"; else \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium \
		&& /usr/bin/chromium --version; fi

# The pages under docs/ and the API reference from the docstrings (Sphinx: MyST, autodoc), every
# warning an error; from scratch each time (-E: autodoc re-reads every docstring).
docs: $(STAMP)
	$(BIN)/python -m sphinx -E -W --keep-going -q -b html docs build/docs
	@echo "docs: build/docs/index.html"

# pycodestyle and pyflakes over the whole tree (pyproject.toml [tool.ruff]).
lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/tacman-drake bench

clean:
	rm -rf $(VENV) *.egg-info build
