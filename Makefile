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
TASK ?= grating
RAW := data/raw/$(TASK)
WORK := data/interim/$(TASK)
REPORTS := reports/$(TASK)
PROCESSED := data/processed/$(TASK)
N_DEMOS ?= 18
SEED ?= 0
# simulate: the MuJoCo grating world and its teacher (default); synthetic: the kinematic generator
SOURCE ?= simulate
SIM_CODE := $(wildcard lfdpipe/sim/*.py) $(wildcard lfdpipe/assets/mjcf/*/*.xml) lfdpipe/synthetic.py $(wildcard lfdpipe/ros2/*.py)

.PHONY: help venv run evaluate-full kinematic wiping test test-slow lint docs bench clean

help: ## List the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  %-12s %s\n", $$1, $$2}'

$(INSTALLED): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,bench,video]'
	@touch $@

venv: $(INSTALLED) ## Create .venv (if missing) and install lfdpipe with its test and benchmark tools

$(RAW)/.complete-$(SOURCE): $(INSTALLED) $(PIPELINE) $(SIM_CODE)
	rm -f $(RAW)/.complete-* $(RAW)/*.mcap
	$(LFDPIPE) $(SOURCE) demos --config $(PIPELINE) --n $(N_DEMOS) --seed $(SEED) --out $(RAW)
	@touch $@

# The stage rules (one per stage: its inputs, the pipeline file and every package module its code
# imports) are generated from the stage list in lfdpipe/stages.py; `lfdpipe stages` prints it.
RAW_MARKER := $(RAW)/.complete-$(SOURCE)
STAGES_MK := $(WORK)/.stages.mk

$(STAGES_MK): $(INSTALLED) $(PIPELINE) $(wildcard lfdpipe/*.py lfdpipe/*/*.py)
	@mkdir -p $(@D)
	$(LFDPIPE) stages --make --config $(PIPELINE) > $@.tmp && mv $@.tmp $@

ifneq ($(filter run evaluate-full,$(MAKECMDGOALS)),)
include $(STAGES_MK)
endif

$(REPORTS)/fsm.md: $(PROCESSED)/fsm.json
	$(LFDPIPE) fsm show $< --out $@

run: $(STAGE_TARGETS) $(REPORTS)/fsm.md ## Main job: grating demonstrations (SOURCE=simulate|synthetic) → dataset → constraints → segments → FSM spec → reports

FULL_REPEATS ?= 3
FULL_LAYOUTS ?= 50
# The full protocol on make run's spec, beside make run's short one (its own folder, so make run never
# overwrites it); then the report again, which shows its summaries.
evaluate-full: run ## Table II with 3 repeats and the generalisation on 50 layouts → reports/<task>/full/ (about 40 min here)
	$(LFDPIPE) evaluate table2 --config $(PIPELINE) --repeats $(FULL_REPEATS) --out $(REPORTS)/full
	$(LFDPIPE) evaluate generalization --config $(PIPELINE) --n $(FULL_LAYOUTS) --out $(REPORTS)/full
	$(LFDPIPE) report --config $(PIPELINE)

kinematic: ## The same chain on demonstrations of the fast kinematic generator (pipelines/grating_kinematic.toml)
	$(MAKE) run PIPELINE=pipelines/grating_kinematic.toml TASK=grating_kinematic SOURCE=synthetic

wiping: $(INSTALLED) ## The chain on the real wiping recordings, as the paper states it and with the tool frame
	for p in pipelines/wiping.toml pipelines/wiping_tool.toml; do \
	  for stage in ingest align frames criteria segment; do $(LFDPIPE) $$stage --config $$p || exit 1; done; \
	  $(LFDPIPE) evaluate segmentation --config $$p && $(LFDPIPE) figures --config $$p || exit 1; \
	  $(LFDPIPE) fit --config $$p || exit 1; \
	  t=$$(basename $$p .toml); $(LFDPIPE) fsm show data/processed/$$t/fsm.json --out reports/$$t/fsm.md >/dev/null || exit 1; \
	done

test: $(INSTALLED) ## Fast test suite (everything not marked slow)
	$(BIN)/pytest -q -m "not slow"

lint: $(INSTALLED) ## ruff (pyflakes and statement errors; configured in pyproject.toml)
	$(BIN)/ruff check lfdpipe tests bench

docs: $(INSTALLED) ## Regenerate docs/cli.md (the commands' --help) and docs/pipeline-files.md (the config's field docs); tests check both
	$(BIN)/python -m lfdpipe.clidoc > docs/cli.md
	$(BIN)/python -m lfdpipe.configdoc > docs/pipeline-files.md

test-slow: $(INSTALLED) ## Slow tests only (CI runs them too)
	$(BIN)/pytest -q -m slow; rc=$$?; [ $$rc -eq 5 ] && exit 0 || exit $$rc

bench: $(INSTALLED) ## Benchmarks (ingest, extraction, simulation, LASA, fit, robustness, replay); reports under reports/bench/
	$(BIN)/python -m bench.ingest_bench --out reports/bench/ingest.md
	$(BIN)/python -m bench.extraction_bench --out reports/bench/extraction.md
	$(BIN)/python -m bench.sim_bench --out reports/bench/sim.md
	$(BIN)/python -m bench.lasa_bench --out reports/bench/lasa.md
	$(BIN)/python -m bench.fit_bench --out reports/bench/fit.md
	$(BIN)/python -m bench.robustness_bench --out reports/bench/robustness.md
	$(BIN)/python -m bench.replay_bench --out reports/bench/replay.md

clean: ## Remove generated data (data/raw, data/interim, data/processed)
	rm -rf data/raw data/interim data/processed
