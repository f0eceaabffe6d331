# Two commands do everything on a fresh machine: `make all` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CONFIG ?= configs/default.yaml
DROWSY := $(BIN)/drowsy --config $(CONFIG)

.PHONY: all quick test venv clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# The pipeline on the embedded default: synthetic DDDB cohort -> extract.
all: $(STAMP)
	$(DROWSY) extract
	$(DROWSY) cache list

quick: $(STAMP)
	$(MAKE) all CONFIG=configs/quick.yaml

test: $(STAMP)
	$(BIN)/python -m pytest -q

clean:
	rm -rf artifacts
