# Quick start: `make demo` and `make test`. Both create .venv once and reuse it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test clean venv

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/bt-run tasks/pick_cup.yaml

test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) runs .pytest_cache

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
