# frog: `make demo` and `make test` each work as the first command on a fresh clone.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
FROG := $(VENV)/bin/frog
STAMP := $(VENV)/.installed-stamp
DEMO_OUT ?= out/demo

.PHONY: install demo test bench lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e ".[test]"
	touch $(STAMP)

demo: install
	$(FROG) calibrate --stereo-dir data/samples/calib-opencv --board 9x6 --square 0.025 \
		-o $(DEMO_OUT)/rig.yaml --force
	$(FROG) rectify --rig $(DEMO_OUT)/rig.yaml --stereo-dir data/samples/calib-opencv \
		-o $(DEMO_OUT)/rectified --preview --force
	$(FROG) info $(DEMO_OUT)/rig.yaml
	@echo "demo outputs in $(DEMO_OUT)/ (rig.yaml, rectified/, rectified/preview/)"

test: install
	$(PY) -m pytest -q -n 2 -m "not slow"

bench: install
	$(PY) bench/bench_calibrate.py

lint: install
	$(VENV)/bin/ruff check frogcli tests bench

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
