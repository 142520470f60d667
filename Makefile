# Two commands on a fresh machine: `make reproduce` and `make test`. Both set up what they need:
# a virtual environment in .venv, Debian's ASL package, and PyNumero's ASL library in .pyomo.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PYOMO_DIR := $(CURDIR)/.pyomo
PYNUMERO_LIB := $(PYOMO_DIR)/lib/libpynumero_ASL.so
ASL_HEADER := /usr/include/ampl-netlib-solvers/asl.h
ASL_LIBRARY := /usr/lib/x86_64-linux-gnu/libamplsolver.so
export PYOMO_CONFIG_DIR := $(PYOMO_DIR)

.PHONY: setup test reproduce robustness tendon knee map clean

setup: $(VENV)/.installed $(PYNUMERO_LIB)
	@$(PY) -m pipelines.runtime.check_setup --if-stale

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -e '.[dev]'
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev,opensim]' \
	  || echo "NOTE: the opensim extra could not be installed here; tests that need OpenSim will be skipped"
	@touch $@

$(ASL_HEADER):
	@if [ "$$(id -u)" != 0 ]; then \
	  echo "Debian's libamplsolver-dev is missing; run as root: apt-get install libamplsolver-dev cmake"; exit 1; fi
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libamplsolver-dev cmake >/dev/null

$(PYNUMERO_LIB): $(ASL_HEADER) $(VENV)/.installed
	@command -v cmake >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq cmake >/dev/null
	$(PY) -m pyomo.contrib.pynumero.build -DASL_INCLUDE_DIR=$(dir $(ASL_HEADER)) \
	  -DASL_LIBRARY=$(ASL_LIBRARY) -DBUILD_AMPLASL_IF_NEEDED=OFF >$(VENV)/pynumero-build.log 2>&1 \
	  || { tail -20 $(VENV)/pynumero-build.log; exit 1; }

test: setup
	$(PY) -m pytest -q

reproduce: setup
	$(PY) -m pipelines.reproduce

# the robustness sweeps (after the study: they reuse its processed trials and cached results);
# JOBS=N sets the workers, SCHEDULER=ADDRESS an existing cluster
robustness: setup
	@[ -n "$$(ls data/processed/*/*.csv 2>/dev/null)" ] || $(PY) -m pipelines.reproduce
	$(PY) -m pipelines.robustness $(if $(JOBS),--jobs $(JOBS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

# the whole study with a compliant tendon beside the rigid one, then the report that quotes it
tendon: setup
	@[ -n "$$(ls data/processed/*/*.csv 2>/dev/null)" ] || $(PY) -m pipelines.reproduce
	$(PY) -m pipelines.tendon $(if $(JOBS),--jobs $(JOBS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))
	$(PY) -m pipelines.reproduce

# the study asked again in the leg driven by its muscles, and the factorial (knee x tendon x delay)
# against the measured EMG, then the report that quotes them
knee: setup
	@[ -n "$$(ls data/processed/*/*.csv 2>/dev/null)" ] || $(PY) -m pipelines.reproduce
	$(PY) -m pipelines.knee $(if $(JOBS),--jobs $(JOBS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))
	$(PY) -m pipelines.reproduce

# the movement map (after the study, whose trials and cache it reuses), and its figure for the README
# (copied only when its bytes changed: the figure is drawn to the same bytes from the same results)
map: setup
	@[ -n "$$(ls data/processed/*/*.csv 2>/dev/null)" ] || $(PY) -m pipelines.reproduce
	$(PY) -m pipelines.robustness --map $(if $(JOBS),--jobs $(JOBS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))
	@cmp -s paper/figures/movement_map.png docs/movement_map.png || cp paper/figures/movement_map.png docs/movement_map.png

clean:
	rm -rf $(VENV) $(PYOMO_DIR)
