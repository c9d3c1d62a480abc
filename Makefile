# Two commands on a fresh machine: `make demo` and `make test`. Both create .venv/ on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
GPC    := $(VENV)/bin/gpc
STAMP  := $(VENV)/.installed
OUT    ?= results

.PHONY: demo test bench venv clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first and exactly: the CPU wheel on disk; anything looser downloads a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(GPC) run online-fbl --quick --out $(OUT)/demo

test: $(STAMP)
	$(PY) -m pytest -q -n 2

bench: $(STAMP)
	$(GPC) bench gp --out $(OUT)/bench/gp
	$(GPC) bench loop --out $(OUT)/bench/loop
	$(GPC) run estimator --out $(OUT)/bench/estimator
	$(GPC) run controllers --out $(OUT)/bench/controllers
	$(GPC) bench sweep --out $(OUT)/bench/sweep

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
