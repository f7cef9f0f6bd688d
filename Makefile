# The README's two commands. Both build .venv from this project's own files with the
# machine's python3, so a fresh clone needs nothing installed by hand.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test run lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check fleetsim tests benchmarks
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

run: $(STAMP)
	MPLBACKEND=Agg $(BIN)/fleetsim run scenarios/e77-nonideal.toml --force

bench: $(STAMP)
	$(BIN)/python benchmarks/throughput.py

clean:
	rm -rf $(VENV) outputs/*/ .pytest_cache
