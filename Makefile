# Two commands do everything on a fresh machine: `make all` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CONFIG ?= configs/default.yaml
DROWSY := $(BIN)/drowsy --config $(CONFIG)
# test files spread over the cores (pytest-xdist), each file on one worker so that its
# module-scoped fixtures (a whole quick pipeline, for one) are built once; in the order
# tests/conftest.py gives them (the longest first: xdist's own order, most tests first, left
# the end-to-end chain running alone at the end)
TEST_WORKERS ?= auto
PYTEST := $(BIN)/python -m pytest -q -p no:cacheprovider -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

.PHONY: all quick paper test test-fast venv clean browser-check

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# The whole pipeline on the embedded default (the synthetic DDDB cohort unless data/dddb holds
# the real one): extract -> sweep-configs (HRV, benchmark, detector) -> train-agent (all four)
# -> evaluate -> report. Every stage is cached: a second run is all cache hits.
all: $(STAMP)
	$(DROWSY) extract
	$(DROWSY) sweep-configs
	$(DROWSY) features
	$(DROWSY) train-agent --algo all
	$(DROWSY) evaluate $(EVALUATE_FLAGS)
	$(DROWSY) report

quick: $(STAMP)
	$(MAKE) all CONFIG=configs/quick.yaml

# Full fidelity: all 66 configurations, the full hyperparameter grid (pruned by successive
# halving), 19 agent runs of 500 episodes, 1000 scenarios and the robustness studies (the
# README gives its measured time per stage on 2 cores).
paper: $(STAMP)
	$(MAKE) all CONFIG=configs/paper.yaml EVALUATE_FLAGS=--robustness

test: $(STAMP)
	$(BIN)/ruff check pipelines drowsycli
	$(BIN)/ruff format --check pipelines drowsycli
	@# mypy (one process, ~40 s cold) runs beside pytest and fills what its workers leave idle;
	@# its report follows pytest's, and either failing fails the target
	$(BIN)/mypy > $(VENV)/mypy.log 2>&1 & mypy=$$!; $(PYTEST); tests=$$?; wait $$mypy; types=$$?; \
	  cat $(VENV)/mypy.log; test $$tests -eq 0 && test $$types -eq 0

# The edit loop: every test not marked slow (the slow tier runs whole stages or the CLI chain);
# `make test` (and CI) runs both tiers.
test-fast: $(STAMP)
	$(PYTEST) -m "not slow"

# The report in a real browser: Debian's Chromium (root or sudo), then the browser test.
browser-check: $(STAMP)
	command -v chromium >/dev/null || (apt-get install -y chromium || sudo apt-get install -y chromium)
	$(BIN)/python -m pytest -q -p no:cacheprovider tests/test_end_to_end.py -k browser -rs

clean:
	rm -rf artifacts results
