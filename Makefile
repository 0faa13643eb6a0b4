# The two commands of the README: `make demo` (the paper's experiment) and `make test`.
# Each sets up .venv on first use: the three packages editable, plus requirements-dev.txt.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The venv is hermetic: a sourced ROS 2 puts its own site-packages on PYTHONPATH (and
# launch_testing's pytest plugin with them, which needs ROS's other Python packages).
# With ROS sourced and the workspace built, run the whole suite, launch tests included,
# with ROS's python instead: python3 -m pytest (see the README).
RUN := env -u PYTHONPATH $(PY)

.PHONY: demo test bench bench-ros stress lint mutation gains clean

$(STAMP): requirements-dev.txt src/pvtol_control/setup.py src/pvtol_sim/setup.py src/pvtol_bridge/setup.py
	env -u PYTHONPATH $(PYTHON) -m venv $(VENV)
	$(RUN) -m pip install --quiet --upgrade pip
	$(RUN) -m pip install --quiet -r requirements-dev.txt
	$(RUN) -m pip install --quiet --no-deps -e src/pvtol_control -e src/pvtol_sim -e src/pvtol_bridge
	touch $(STAMP)

demo: $(STAMP)
	$(RUN) -m pvtol_sim --config paper.yaml --csv out/paper.csv --plot out/paper.png
	$(RUN) -m pvtol_control.core.gains config/paper.yaml

# On every core (pytest-xdist): the flights against the vehicle simulator are each a
# process's work of seconds.
test: $(STAMP)
	$(RUN) -m pytest -n auto

bench: $(STAMP)
	$(RUN) bench/run.py

# Hostile input and faults (no ROS; a few minutes): figures, then one JSON line; exits 1
# when a bound is broken.
stress: $(STAMP)
	$(RUN) bench/stress_run.py

# Under a sourced ROS 2 with the workspace built (ROS's python, not the venv); without
# them it says why and exits 0.
bench-ros:
	$(PYTHON) bench/ros_bench.py

# Mutation testing of the bridge's transition table (machine.py; a minute): the score and
# every survivor; exits 1 below 95 %.  MODULES=core.py (or several) mutates others.
mutation: $(STAMP)
	$(RUN) tools/mutation.py $(MODULES)

# The gain designer (docs/gains.md; about half a minute): the designed files of config/
# for the paper's model and for ArduCopter SITL's calibrated vehicle, and the trade figure.
gains: $(STAMP)
	$(RUN) -m pvtol_control.core.design --quiet --out config/designed_paper.yaml \
	    --figure out/gains.png
	$(RUN) -m pvtol_control.core.design --quiet --step 1.0 1.5 --tilt-deg 0 --room 0.15 \
	    --climb 1.5 --max-pitch-deg 10 --vehicle mavlink_ardupilot_sitl.yaml \
	    --out config/designed_ardupilot_sitl.yaml

lint: $(STAMP)
	$(RUN) -m flake8

clean:
	rm -rf $(VENV) out build install log .pytest_cache .hypothesis
