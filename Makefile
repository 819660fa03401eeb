# bodyimage_lite: `make reproduce` (set up + main job) and `make test` (set up + all tests).
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup pepper reproduce test lab bench clean-data

$(STAMP): environment.txt pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11)' 2>/dev/null || { \
	  echo "error: bodyimage_lite needs Python 3.11 (pybullet has no wheels for newer ones)."; \
	  echo "       Install it (e.g. pyenv install 3.11) or run: make PYTHON=/path/to/python3.11 ..."; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP)

setup: $(STAMP) pepper

# Shows where SoftBank's licence is and asks for acceptance (or BODYIMAGE_ACCEPT_PEPPER_LICENSE=1).
pepper: $(STAMP)
	@$(BIN)/bodyimage setup-pepper

reproduce: setup
	$(BIN)/bodyimage reproduce --profile quick

test: setup
	BODYIMAGE_FAST=1 $(BIN)/python -m pytest

lab: setup
	$(BIN)/jupyter lab notebooks/

bench: setup
	$(BIN)/python benchmarks/bench_synthesis.py
	$(BIN)/python benchmarks/bench_training.py
