# helisym: two commands on a fresh machine.
#   make study   -> creates .venv, installs, runs the main study into results/
#   make test    -> creates .venv if needed, runs the test suite
#   make test-fast -> the fast modules only (tests/conftest.py), for the edit loop
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= results

.PHONY: study test test-fast venv bench docs clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# one OpenBLAS thread unless set: the study's dense algebra (218 x 218) is slower threaded on a
# shared 2-core machine, and its results do not then depend on the machine's core count
study: $(STAMP)
	OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1} $(VENV)/bin/helisym study --out $(OUT) --overwrite

# pytest-xdist: one worker per core (CI has 2), whole modules per worker (their fixtures built once)
JOBS ?= $(shell nproc 2>/dev/null || echo 2)

test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -n $(JOBS) --dist loadfile

test-fast: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -m "not slow" -n $(JOBS) --dist loadfile

bench: $(STAMP)
	$(PY) benchmarks/run.py

docs: $(STAMP)
	$(PY) docs/gen_api.py

clean:
	rm -rf $(VENV) build *.egg-info
