# Two commands do everything on a fresh machine: `make demo` and `make test`.
# Each creates and fills the local virtual environment on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: demo test test-loaded bench venv clean

venv: $(VENV)/.installed

# setup.py and the C++ sources too: the install compiles them into the checkout.
# Built for this CPU, as a robot computer's build would be (README, "Numbers"): our plain-CPython
# kernels (SEIKO_MARCH) and the QP solver DAQP, from its source (its wheel is SSE2-only; built
# with AVX2/FMA its update takes ~10 µs less of a Talos step). MARCH= (empty) keeps both portable.
MARCH ?= native

$(VENV)/.installed: pyproject.toml setup.py $(wildcard seiko/*.cpp seiko/*.hpp)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	SEIKO_MARCH=$(MARCH) $(BIN)/python -m pip install --quiet -e '.[test]'
	$(if $(MARCH),CFLAGS=-march=$(MARCH) $(BIN)/python -m pip install --quiet --force-reinstall --no-deps --no-cache-dir --no-binary daqp \
	    daqp==$$($(BIN)/python -c 'import importlib.metadata as m; print(m.version("daqp"))'))
	touch $@

demo: venv
	$(BIN)/seiko demo

# Two workers (pytest-xdist): half the wall time on two cores; `pytest` alone runs one.
# The 15 slowest tests are listed at the end: where the suite's time goes, run by run.
test: venv
	$(BIN)/python -m pytest -n 2 --dist worksteal --durations=15

# The suite with both cores kept busy beside it: what CI on a shared machine may be like.
test-loaded: venv
	$(BIN)/python -m pytest -n 2 --dist worksteal --durations=15 --cpu-hog 2

bench: venv
	$(BIN)/seiko bench

clean:
	rm -rf $(VENV) build *.egg-info seiko/_*.so
