# bendact — set-up and main jobs. Every target creates .venv and installs the package first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.bendact-installed
OUT    ?= outputs
# optional extras installed with the package (CI adds `cluster`: the Dask tests then run too)
EXTRAS ?= test

.PHONY: install run test test-all figures bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[$(EXTRAS)]'
	@touch $(STAMP)

install: $(STAMP)

# The main job: every shipped config of every command, results under outputs/<command>/<config>/.
run: $(STAMP)
	@$(BIN)/python scripts/run_configs.py --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# Includes the tests marked slow (long grids, fine meshes).
test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m ""

# Thesis figures reproduced from configs/ (sweeps included), written under outputs/.
figures: $(STAMP)
	@$(BIN)/python scripts/run_configs.py --out $(OUT) --figures

bench: $(STAMP)
	@for script in benchmarks/bench_*.py; do echo "== $$script"; $(BIN)/python $$script || exit 1; done

clean:
	rm -rf $(OUT) .pytest_cache
