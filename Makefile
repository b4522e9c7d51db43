# make fly   - fly the square on loopback (both controllers, then a report) and keep runs/<time>/
# make test  - the whole test suite (units, protocol conformance, end to end)
# make lint  - ruff
# make bench - the benchmarks in bench/ (tables on stdout, JSON in bench/out/)
#
# Variables: CONTROLLER=NAME|both|all (both; NAME from flightkit/controllers.py), SEED=N (0), OUT=DIR (runs/<time>),
#            SITL_ARGS="--wind=3,0,0 --mass-scale=1.2" (extra plant flags), PYTEST_ARGS="-k mission"
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.stamp-install
CONTROLLER ?= both
SEED ?= 0
OUT ?= runs/$(shell date +%Y%m%d-%H%M%S)
SITL_ARGS ?=
PYTEST_ARGS ?=

.PHONY: venv fly test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

venv: $(STAMP)

fly: $(STAMP)
	$(BIN)/flystack fly --controller $(CONTROLLER) --seed $(SEED) --out $(OUT) \
		$(foreach a,$(SITL_ARGS),--sitl-arg=$(a))

test: $(STAMP)
	$(BIN)/pytest $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	@set -e; for script in bench/bench_*.py; do \
		module=bench.$$(basename $$script .py); echo "== $$module"; $(BIN)/python -m $$module; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache bench/out
