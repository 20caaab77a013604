# Two entry points on a fresh machine: `make demo` (main job) and `make test` (test suite).
# Both create the virtual environment in .venv/ first.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: venv demo test test-slow lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	# torch is an optional extra; 2.13.0 has a CPU build on the test machines' disk.
	$(VENV)/bin/pip install --quiet "torch==2.13.0"
	$(VENV)/bin/pip install --quiet -e ".[torch,onnx,sim,viz,ros,rerun,ray,dev]"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/egonav demo --out demo-output

# Two test workers (pytest-xdist), one file each at a time so that a file's shared fixtures are built once.
test: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/python -m pytest -q -n 2 --dist loadfile

test-slow: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/python -m pytest -q -n 2 --dist loadfile -m slow

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples

clean:
	rm -rf $(VENV) demo-output
