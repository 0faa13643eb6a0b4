# The two commands of the README: `make demo` (the paper's experiment) and `make test`.
# Each sets up .venv on first use: the three packages editable, plus requirements-dev.txt.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint gains clean

$(STAMP): requirements-dev.txt src/pvtol_control/setup.py src/pvtol_sim/setup.py src/pvtol_bridge/setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements-dev.txt
	$(PY) -m pip install --quiet --no-deps -e src/pvtol_control -e src/pvtol_sim -e src/pvtol_bridge
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m pvtol_sim --config paper.yaml --csv out/paper.csv --plot out/paper.png
	$(PY) -m pvtol_control.gains config/paper.yaml

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) bench/run.py

lint: $(STAMP)
	$(PY) -m flake8

clean:
	rm -rf $(VENV) out build install log .pytest_cache .hypothesis
