# lfdpipe — the documented entry points; `lfdpipe run` does the stage work (lfdpipe/stages.py).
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
REPORTS := reports/$(TASK)

.PHONY: help venv run evaluate-full kinematic wiping stirring grasp bulb transport test test-slow lint docs bench bench-cycles clean

help: ## List the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	  awk 'BEGIN {FS = ":.*## "}; {printf "  %-13s %s\n", $$1, $$2}'

$(INSTALLED): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,bench,video]'
	@touch $@

venv: $(INSTALLED) ## Create .venv (if missing) and install lfdpipe with its test and benchmark tools

# The stages, their order and what each depends on are declared once, in lfdpipe/stages.py;
# `lfdpipe run` skips the stages whose inputs, config and code are unchanged (docs/running.md).
run: $(INSTALLED) ## Main job: simulated grating demonstrations → dataset → constraints → segments → FSM spec → replay → evaluation → report
	$(LFDPIPE) run $(PIPELINE)

FULL_REPEATS ?= 3
FULL_LAYOUTS ?= 50
# The full protocol on make run's spec, beside make run's short one (its own folder, so make run never
# overwrites it); then the report again, which shows its summaries.
evaluate-full: run ## Table II with 3 repeats and the generalisation on 50 layouts → reports/<task>/full/ (about 25 min here)
	$(LFDPIPE) evaluate table2 --config $(PIPELINE) --repeats $(FULL_REPEATS) --out $(REPORTS)/full
	$(LFDPIPE) evaluate generalization --config $(PIPELINE) --n $(FULL_LAYOUTS) --out $(REPORTS)/full
	$(LFDPIPE) run $(PIPELINE) --from report

kinematic: $(INSTALLED) ## The same chain on demonstrations of the fast kinematic generator (pipelines/grating_kinematic.toml)
	$(LFDPIPE) run pipelines/grating_kinematic.toml

wiping: $(INSTALLED) ## The chain on the real wiping recordings, as the paper states it and with the tool frame
	$(LFDPIPE) run pipelines/wiping.toml
	$(LFDPIPE) run pipelines/wiping_tool.toml

stirring: $(INSTALLED) ## Two arms (HRI'14): simulated stirring demonstrations, right arm then left arm active → per-arm constraints → dominance → spec of both arms → replay of both arms and its baselines → report
	$(LFDPIPE) run pipelines/stirring.toml
	$(LFDPIPE) run pipelines/stirring_left.toml

grasp: $(INSTALLED) ## Robust grasping (ICRA'14, issue 16 a): perturbed hand grasps + workspace sweeps → eq. 9 stiffness and eq. 10 workspace GMM → grasp spec → recovery and perturbation evaluation → reports/grasp/report.md
	$(LFDPIPE) run pipelines/grasp.toml

bulb: $(INSTALLED) ## The hand screws a bulb in (Li et al. 2014, V-C): simulated demonstrations with a progress-dependent stiffness → K(φ) from windowed constrained least squares → Algorithm 1 vs constant stiffness → reports/bulb/report.md
	$(LFDPIPE) run pipelines/bulb.toml

transport: $(INSTALLED) ## Joint transport (Agravante et al., ICRA'14): simulated dyads → constant-velocity primitives → FSM with haptic cues → the robot (admittance + FSM + vision PD) over 50 random runs against the passive follower and vision only → reports/transport/report.md
	$(LFDPIPE) run pipelines/transport.toml

test: $(INSTALLED) ## Fast test suite (everything not marked slow)
	$(BIN)/pytest -q -m "not slow"

lint: $(INSTALLED) ## ruff (pyflakes and statement errors; configured in pyproject.toml)
	$(BIN)/ruff check lfdpipe tests bench

docs: $(INSTALLED) ## Regenerate docs/cli.md (the commands' --help) and docs/pipeline-files.md (the config's field docs); tests check both
	$(BIN)/python -m lfdpipe.clidoc > docs/cli.md
	$(BIN)/python -m lfdpipe.configdoc > docs/pipeline-files.md

test-slow: $(INSTALLED) ## Slow tests only (CI runs them too)
	$(BIN)/pytest -q -m slow; rc=$$?; [ $$rc -eq 5 ] && exit 0 || exit $$rc

bench: $(INSTALLED) ## Benchmarks (ingest, extraction, simulation (grating, stirring, hand), LASA, fit, robustness, replay, batch, segmenters); reports under reports/bench/
	$(BIN)/python -m bench.ingest_bench --out reports/bench/ingest.md
	$(BIN)/python -m bench.extraction_bench --out reports/bench/extraction.md
	$(BIN)/python -m bench.sim_bench --out reports/bench/sim.md
	$(BIN)/python -m bench.stirring_bench --out reports/bench/stirring.md
	$(BIN)/python -m bench.hand_bench --out reports/bench/hand.md
	$(BIN)/python -m bench.dominance_bench --out reports/bench/dominance.md
	$(BIN)/python -m bench.lasa_bench --out reports/bench/lasa.md
	$(BIN)/python -m bench.fit_bench --out reports/bench/fit.md
	$(BIN)/python -m bench.robustness_bench --out reports/bench/robustness.md
	$(BIN)/python -m bench.replay_bench --out reports/bench/replay.md
	$(BIN)/python -m bench.batch_bench --out reports/bench/batch.md
	$(BIN)/python -m bench.segmenters_bench --out reports/bench/segmenters.md

bench-cycles: $(INSTALLED) ## FSM cycles from recurring labels on the peeling task, 10 seeds (about 13 min) → reports/bench/cycles.md
	$(BIN)/python -m bench.cycles_bench --out reports/bench/cycles.md

clean: ## Remove generated data (data/raw, data/interim, data/processed; the manifests with them)
	rm -rf data/raw data/interim data/processed
