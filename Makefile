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
	@echo "== capture: Orbit, Target, Chaser, Controller (two-layer MPC), RG2, Contact in our master"
	$(BIN)/hils run master/scripts/capture.py --out runs/demo-capture
	@echo "== digital twin: run report (report.html) and Rerun replay of the capture"
	$(BIN)/hils twin report runs/demo-capture
	$(BIN)/hils twin replay runs/demo-capture -o runs/demo-capture/replay.rrd
	@echo "== capture summary (runs/demo-capture/summary.json)"
	@$(BIN)/python -c "import json; s = json.load(open('runs/demo-capture/summary.json')); [print(f'  {k}: {s[k]}') for k in ('captured', 'phase_final', 't_capture_s', 'grasp_pos_err_mm', 'grasp_att_err_deg', 'peak_force_N', 'peak_torque_Nm', 'base_att_excursion_deg', 'residual_rate_deg_s', 'mpc_solve_ms_p50', 'mpc_solve_ms_p99', 'sim_time_s', 'wall_time_s', 'rtf')]"
	@echo "== the capture with the lab in the loop: UR5e on the rail, UR10 with the mock-up, Hex-E, delay compensation on"
	$(BIN)/hils run master/scripts/capture_hil.py --out runs/demo-capture-hil
	@echo "== collision preview of its lab commands (exit 1 = not clear: the findings are the output)"
	-$(BIN)/hils twin preview runs/demo-capture-hil
	$(BIN)/hils twin report runs/demo-capture-hil
	$(BIN)/hils twin replay runs/demo-capture-hil -o runs/demo-capture-hil/replay.rrd
	@echo "== project FMUs checked in fmpy's validator, our master and libcosim"
	$(BIN)/hils fmus check

test: $(STAMP)
	$(BIN)/python -m pytest -q

check: fmus
	$(BIN)/hils fmus check

bench: $(STAMP)
	$(BIN)/hils bench master
	$(BIN)/python -m bench.physics_bench
	$(BIN)/python -m bench.capture_bench
	$(BIN)/python -m bench.twin_bench
	$(BIN)/python -m bench.lab_mapping_bench
	$(BIN)/python -m bench.hil_bench

clean:
	rm -rf fmus/dist runs bench/out
