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

# ---- documentation: `make docs` builds the site (warnings are errors, the gallery runs); `make docs-check`
# builds it from a clean tree and checks it in headless Chromium (installs the Debian chromium when missing).
DOCS_STAMP := $(VENV)/.docs-installed
DOCS_HTML  := docs/_build/html

$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

.PHONY: docs docs-clean docs-check docs-figures
docs: $(DOCS_STAMP)
	MPLBACKEND=agg $(PY) -m sphinx -b html -W --keep-going docs $(DOCS_HTML)

docs-clean:
	rm -rf docs/_build docs/gallery docs/api/generated docs/api/*.rst docs/sg_execution_times.rst

docs-check: docs-clean $(DOCS_STAMP)
	command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	MPLBACKEND=agg $(PY) -m sphinx -b html -W --keep-going docs $(DOCS_HTML)
	$(PY) scripts/docs_browser_check.py $(DOCS_HTML) --screenshots docs/_build/screenshots

docs-figures: $(STAMP)   # re-run the experiments (--quick) whose figures the experiment pages show
	MPLBACKEND=agg $(PY) scripts/docs_experiment_figures.py
