# Two commands do all set-up on a fresh machine (see README "Quickstart"):
#   make run    create .venv, install musclegym, group the muscles of the default body
#   make test   install the test extras (pytest, and Ray RLlib for the per-group RLlib tests)
#               and run the whole test suite
PYTHON ?= python3
VENV ?= .venv
# A CPU build of torch. Elsewhere than our CI machines, add the CPU wheel index, e.g.
#   make run TORCH_INDEX="--index-url https://download.pytorch.org/whl/cpu"
TORCH ?= torch==2.13.0
TORCH_INDEX ?=
BODY ?= musashi
OUT ?= out
export MUJOCO_GL ?= egl

BIN := $(VENV)/bin

.PHONY: run test install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install $(TORCH_INDEX) "$(TORCH)"
	$(BIN)/pip install -e .
	touch $@

# The test extras include the optional Ray RLlib extra, so its local-mode tests run too
# (Ray pins gymnasium 1.2.2; the whole suite is tested on it).
$(VENV)/.installed-test: $(VENV)/.installed
	$(BIN)/pip install -e ".[test,ray]"
	touch $@

install: $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/musclegym group $(BODY) --out $(OUT)/$(BODY).json

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest -ra

clean:
	rm -rf $(VENV) $(OUT)
