# svgpipe: the commands the README shows. On a fresh clone `make demo` and `make test` are all you need.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.svgpipe-installed

.PHONY: install demo test bench lint clean mutants

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install svgpipe with its test extras

# byte-compile svgpipe up front: where PYTHONDONTWRITEBYTECODE is set (CI images) every process would
# otherwise compile all its modules again (~0.3 s per process); a no-op when the .pyc files are current
PYC := $(BIN)/python -m compileall -q svgpipe bench > /dev/null

demo: $(STAMP)  ## run the whole pipeline on the bundled dataset -> runs/demo/
	$(PYC)
	$(BIN)/svgpipe run configs/demo.yaml

# BLAS on one thread, as `svgpipe` itself runs it (svgpipe/__main__.py): small matrices, deterministic results
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1

# the report's real-browser test needs chromium and its driver (Debian packages)
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
$(CHROMIUM):
	$(SUDO) apt-get install -y -q chromium chromium-driver || \
	  ($(SUDO) apt-get update -q && $(SUDO) apt-get install -y -q chromium chromium-driver)

# the FMU export's tests compile the generated C with the system compiler (Debian's gcc)
GCC := /usr/bin/gcc
$(GCC):
	$(SUDO) apt-get install -y -q gcc || ($(SUDO) apt-get update -q && $(SUDO) apt-get install -y -q gcc)

test: $(STAMP) $(CHROMIUM) $(GCC)  ## the test suite (what CI runs)
	$(PYC)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --durations=20

bench: $(STAMP)  ## benchmarks: ours vs the naive path, figures -> bench/results.json
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	$(PYC)
	$(BIN)/python -m bench

lint: $(STAMP)
	$(BIN)/ruff check .

mutants: $(STAMP)  ## mutation testing (mutmut) of physics/, ident/, control/, stages/, each module vs its own tests; not in CI
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/python tools/mutants.py $(MUTANTS)

clean:
	rm -rf runs/ .pytest_cache .ruff_cache
