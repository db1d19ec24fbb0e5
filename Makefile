# `make demo` and `make test` each create .venv, install the package and run.
PYTHON ?= python3
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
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

bench: $(STAMP)
	$(BIN)/tacman-drake bench

clean:
	rm -rf $(VENV) *.egg-info
