# bodyimage_lite: `make reproduce` (set up + main job) and `make test` (set up + all tests).
# BIN is Linux and macOS's layout; on Windows use kit.py (README).
VENV   ?= .venv
# The Python: PYTHON=... when given; else the one $(VENV) was made with; else the newest supported on
# PATH (python3.13, python3.12, python3.11) that runs: a pyenv shim of a version not active is on PATH yet fails.
PYTHON ?= $(shell v=$$(sed -n 's/^version *= *\([0-9]*\.[0-9]*\).*/\1/p' $(VENV)/pyvenv.cfg 2>/dev/null); \
  for p in $${v:+python$$v} python3.13 python3.12 python3.11; do \
  $$p -c '' >/dev/null 2>&1 && { echo $$p; break; }; done)
ifeq ($(strip $(PYTHON)),)
$(error no supported Python on PATH: the kit needs Python 3.13, 3.12 or 3.11 (python3.13 ...). Install one \
  (python.org, Homebrew: brew install python@3.13, Debian/Ubuntu: apt install python3.13-venv), or name it: \
  make PYTHON=/path/to/python3.13 ...)
endif
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: which-python colab setup pepper reproduce test lint lab bench pretrained notebooks notebooks-executed student explorer \
	babbling time-to-quality ablation

# kit.py makes the venv with $(PYTHON) (3.11, 3.12 or 3.13) and installs requirements/py3.X.txt.
$(STAMP): requirements/py3.11.txt requirements/py3.12.txt requirements/py3.13.txt requirements/no-deps.txt pyproject.toml
	@echo "using $(PYTHON) ($$(command -v $(PYTHON))); make PYTHON=python3.X ... picks another"
	$(PYTHON) kit.py setup --venv $(VENV)

setup: $(STAMP) pepper

# The Python that make chose, and why (the set-up also says it when it makes $(VENV)).
which-python:
	@echo "$(PYTHON)"

# Shows where SoftBank's licence is and asks for acceptance (or BODYIMAGE_ACCEPT_PEPPER_LICENSE=1).
pepper: $(STAMP)
	@$(BIN)/bodyimage setup-pepper

reproduce: setup
	$(BIN)/bodyimage reproduce --profile quick

# The tests also start a local Ray cluster (the sweeps' engine): kit.py installs Ray once.
test: setup lint
	$(PYTHON) kit.py setup --venv $(VENV) --with-ray
	BODYIMAGE_FAST=1 $(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff format --check . && $(BIN)/ruff check .

# The lessons' sources are notebooks/0N_name.py (jupytext percent format); these write the notebooks.
# notebooks: both editions, notebooks/0N_name.ipynb (instructor: unchanged cells keep their outputs) and
# notebooks/student/0N_name.ipynb (both committed, so that Colab opens them), and the README's Colab links.
notebooks: $(STAMP)
	$(BIN)/python notebooks/editions.py both

# colab: the course's repository (REPO=owner/name, e.g. your school's fork) for every Colab link and for
# the lessons' first cell, which clones the kit from it; then commit notebooks/ and README.md.
colab: $(STAMP)
	@test -n "$(REPO)" || { echo "usage: make colab REPO=owner/name (your course's copy of this repository on GitHub)"; exit 2; }
	$(BIN)/python notebooks/editions.py course $(REPO)

# notebooks-executed: the same, then run each one (without BODYIMAGE_FAST) and store every output.
notebooks-executed: setup
	$(BIN)/python notebooks/editions.py instructor --execute

# student: notebooks/student/0N_name.ipynb only: no outputs, exercise solutions stubbed.
student: $(STAMP)
	$(BIN)/python notebooks/editions.py student

lab: setup
	$(BIN)/jupyter lab notebooks/

# The explorer as a web page (Voila, no code shown): http://127.0.0.1:8866 (PORT=... to change).
# Without Pepper's meshes (licence declined) it still runs: the truth panels use the test set.
# MODEL=data/pretrained/scenarios/head explores another model (a run folder or a model.pt).
PORT ?= 8866
MODEL ?= pretrained
explorer: $(STAMP)
	-@$(BIN)/bodyimage setup-pepper
	$(BIN)/python -m bodyimage_lite.explorer.app --port $(PORT) --model $(MODEL)

# The experiments of docs/experiments.md (each continues where it stopped; see its section for the cost).
ablation: setup
	$(BIN)/bodyimage ablate
babbling: setup
	$(BIN)/bodyimage babbling   # the shipped settings: 30x40, n = 250 ... 16000, 5000 steps a run
time-to-quality: setup
	$(BIN)/bodyimage time-to-quality

bench: setup
	$(BIN)/python benchmarks/bench_synthesis.py
	$(BIN)/python benchmarks/bench_training.py

# How data/pretrained/ was made: the paper's network, losses and schedule (50,000 iterations of 100,
# LR 1e-3 -> 1e-5; about 4.5-6 h on a 2-core Xeon with AMX-BF16, days on a CPU with AVX2 only, so it
# checkpoints and continues with --resume), then evaluated on the test set.
PRETRAINED_RUN := runs/paper5m
pretrained: setup
	$(BIN)/bodyimage generate --if-missing --n 8000 --seed 0 --out data/pepper_train.npz
	$(BIN)/bodyimage generate --if-missing --n 2000 --seed 1 --out data/pepper_test.npz
	@# trained once: a finished run (its model.pt) is kept, a stopped one continues
	$(BIN)/bodyimage train --if-unfinished --data data/pepper_train.npz --out $(PRETRAINED_RUN) \
	  --profile paper --checkpoint-every 500 --figure-every 10000
	mkdir -p data/pretrained
	cp $(PRETRAINED_RUN)/model.pt $(PRETRAINED_RUN)/threshold.json $(PRETRAINED_RUN)/config.json \
	  $(PRETRAINED_RUN)/environment.json $(PRETRAINED_RUN)/losses.csv data/pretrained/
	$(BIN)/bodyimage evaluate --run pretrained --test data/pepper_test.npz --train data/pepper_train.npz
