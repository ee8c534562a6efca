# lfdpipe — stage targets chain through the folders of the pipeline file.
# `make help` lists the targets.

.DELETE_ON_ERROR:
.DEFAULT_GOAL := help
SHELL := bash

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LFDPIPE := $(BIN)/lfdpipe
INSTALLED := $(VENV)/.installed

PIPELINE ?= pipelines/grating.toml
TASK := grating
RAW := data/raw/$(TASK)
WORK := data/interim/$(TASK)
N_DEMOS ?= 18
SEED ?= 0

INGEST_CODE := $(wildcard lfdpipe/ingest/*.py) lfdpipe/records.py lfdpipe/io.py lfdpipe/config.py

.PHONY: help venv run test test-slow bench clean

help: ## List the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  %-12s %s\n", $$1, $$2}'

$(INSTALLED): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	@touch $@

venv: $(INSTALLED) ## Create .venv (if missing) and install lfdpipe with its test tools

$(RAW)/.complete: $(INSTALLED) $(PIPELINE) lfdpipe/synthetic.py lfdpipe/ros2msg.py
	$(LFDPIPE) synthetic demos --config $(PIPELINE) --n $(N_DEMOS) --seed $(SEED) --out $(RAW)
	@touch $@

$(WORK)/demos/ingest_report.json: $(RAW)/.complete $(PIPELINE) $(INGEST_CODE)
	$(LFDPIPE) ingest --config $(PIPELINE)

run: $(WORK)/demos/ingest_report.json ## Main job on the embedded default (grating demonstrations → dataset)

test: $(INSTALLED) ## Fast test suite (everything not marked slow)
	$(BIN)/pytest -q -m "not slow"

test-slow: $(INSTALLED) ## Slow tests only (CI runs them too)
	$(BIN)/pytest -q -m slow; rc=$$?; [ $$rc -eq 5 ] && exit 0 || exit $$rc

bench: $(INSTALLED) ## Benchmarks; reports under reports/bench/
	$(BIN)/python -m bench.ingest_bench --out reports/bench/ingest.md

clean: ## Remove generated data (data/raw, data/interim, data/processed)
	rm -rf data/raw data/interim data/processed
