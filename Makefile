# Quick start: `make demo` and `make test`. Both create .venv once and reuse it, installing the exact
# versions of requirements.lock (`make lock` makes it anew from pyproject.toml's ranges).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock

.PHONY: demo test clean venv lock test-lowest

$(STAMP): pyproject.toml $(LOCK)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/bt-run tasks/pick_cup.yaml

test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) $(LOCK_VENV) $(LOWEST_VENV) runs .pytest_cache

# The lock file: the newest versions pyproject.toml allows (with the dev extras), resolved in a
# fresh venv and frozen. Run it to upgrade, then `make test`, and commit requirements.lock.
LOCK_VENV := .venv-lock
lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install --quiet -e '.[dev]'
	{ echo "# Exact versions \`make demo\` and \`make test\` install (pip install -c requirements.lock -e '.[dev]')."; \
	  echo "# Made on Python $$($(LOCK_VENV)/bin/python -c 'import platform; print(platform.python_version(), platform.machine())') by \`make lock\`, which resolves pyproject.toml's ranges afresh"; \
	  echo "# in a new venv; see README \"Installing and upgrading dependencies\"."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --exclude-editable | grep -v -e '^#' -e '^-e '; } > $(LOCK).tmp
	mv $(LOCK).tmp $(LOCK)
	rm -rf $(LOCK_VENV)

# The lowest versions pyproject.toml allows for its direct dependencies (uv's lowest-direct
# resolution; wheels only), checked by a fast part of the suite: the task language and its
# validation (py_trees, pydantic, pyyaml), the schema (jsonschema), the recorders (rerun-sdk,
# pyarrow, pillow, mcap, mcap-ros2-support) and a pick on the plant (pybullet, numpy, scipy).
# ray is left out (its backend has its own tests in the main suite).
LOWEST_VENV := .venv-lowest
LOWEST_STAMP := $(LOWEST_VENV)/.installed
UV_VERSION := 0.13.15
LOWEST_TESTS := tests/test_yaml_errors.py tests/test_lang_tasks.py tests/test_lang_tools.py \
	tests/test_log_mcap.py tests/test_log_recording.py tests/test_pick_cup.py

$(LOWEST_STAMP): pyproject.toml
	test -x $(LOWEST_VENV)/bin/python || $(PYTHON) -m venv $(LOWEST_VENV)
	$(LOWEST_VENV)/bin/python -m pip install --quiet 'uv==$(UV_VERSION)'
	$(LOWEST_VENV)/bin/uv pip install --quiet --python $(LOWEST_VENV)/bin/python --resolution lowest-direct \
		--only-binary :all: -e '.[test]'
	touch $(LOWEST_STAMP)

test-lowest: $(LOWEST_STAMP)
	$(LOWEST_VENV)/bin/python -m pip list 2>/dev/null | grep -i -E '^(py.trees|pybullet|numpy|pydantic|pyyaml|rerun-sdk|pyarrow|scipy|tqdm|mcap|mcap-ros2-support|pytest|jsonschema|pillow) '
	$(LOWEST_VENV)/bin/python -m pytest -p no:cacheprovider $(LOWEST_TESTS)

# Benchmarks (bench/bench_*.py), in CPU time, printed and kept in runs/bench/latest.txt; the last
# table lists every target of every benchmark and whether it holds. BENCH=loop runs bench_loop.py only.
.PHONY: bench
bench: $(STAMP)
	$(BIN)/python bench/run_all.py $(if $(BENCH),-k $(BENCH))

# Static checks: ruff (rules in pyproject.toml [tool.ruff]) over the whole tree, and mypy (pydantic
# plugin) over the modules listed in [tool.mypy] files, the ones that are clean so far.
.PHONY: lint
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

# The quick tier, under a minute on an idle machine: imports and layers, loading and its error
# messages, the language tools, and tree semantics (control flow ticked without the arm). `make
# test` still runs everything, these included.
TEST_FAST := tests/test_imports.py tests/test_yaml_errors.py tests/test_lang_errors.py \
	tests/test_lang_tools.py tests/test_tree_semantics.py tests/test_lang_control.py \
	tests/test_lang_subtrees.py tests/test_lang_conditions.py
.PHONY: test-fast
test-fast: $(STAMP)
	$(BIN)/python -m pytest $(TEST_FAST)
