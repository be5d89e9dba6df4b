# Two commands do everything: `make demo` and `make test`. The .venv is created from requirements.lock.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test fmus check bench clean

$(STAMP): requirements.lock pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

fmus: $(STAMP)
	$(BIN)/hils fmus build

demo: fmus
	@echo "== space segment (Orbit -> Target, Chaser): the most complete system until the capture scenario exists"
	$(BIN)/hils run master/scripts/space_segment.py --out runs/demo-space-segment
	@echo "== project FMUs checked in fmpy's validator, our master and libcosim"
	$(BIN)/hils fmus check

test: $(STAMP)
	$(BIN)/python -m pytest -q

check: fmus
	$(BIN)/hils fmus check

bench: $(STAMP)
	$(BIN)/hils bench master
	$(BIN)/python -m bench.physics_bench

clean:
	rm -rf fmus/dist runs bench/out
