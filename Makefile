# Two commands on a fresh machine: `make demo` and `make test`. Both create .venv/ on first use, with the exact
# versions of requirements.lock (every direct and transitive dependency, the installer tools included).
#
#   make lock         refresh requirements.lock: the newest versions pyproject.toml allows, resolved for this
#                     machine kind (CPython 3.11, Linux x86_64, the CPU torch wheel on disk)
#   make test-latest  the suite on the newest allowed versions, in .venv-latest/ (upstream drift shows up here)
#   make smoke        every command's --quick through the real CLI (part of make test)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
GPC    := $(VENV)/bin/gpc
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock
EXTRAS := test docs
OUT    ?= results
UV     := uv==0.13.8
# pip finds the CPU torch wheel through this folder (also set by the machine's pip configuration)
WHEELS := $(wildcard /opt/wheels)
FIND   := $(if $(WHEELS),--find-links $(WHEELS),)

.PHONY: demo test smoke bench venv lock test-latest clean

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	# exactly the locked versions, nothing resolved here: --no-deps, then pip check proves the set is complete
	$(PY) -m pip install --quiet $(FIND) "pip==$$(sed -n 's/^pip==//p' $(LOCK))"
	$(PY) -m pip install --quiet $(FIND) --no-deps -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(GPC) run online-fbl --quick --out $(OUT)/demo

test: $(STAMP)
	$(PY) -m pytest -q -n 2
	$(MAKE) smoke

smoke: $(STAMP)
	$(PY) scripts/smoke.py --workers 2

bench: $(STAMP)
	$(GPC) bench gp --out $(OUT)/bench/gp
	$(GPC) bench loop --out $(OUT)/bench/loop
	$(GPC) run estimator --out $(OUT)/bench/estimator
	$(GPC) run controllers --out $(OUT)/bench/controllers
	$(GPC) bench sweep --out $(OUT)/bench/sweep

lock:
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet $(UV)
	.venv-lock/bin/uv pip compile pyproject.toml scripts/lock-tools.in $(foreach e,$(EXTRAS),--extra $(e)) \
	    --python-version 3.11 --python-platform x86_64-manylinux_2_28 $(FIND) --no-emit-find-links \
	    --custom-compile-command "make lock" --upgrade -o $(LOCK)

test-latest:
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python -m pip install --quiet --upgrade pip
	.venv-latest/bin/python -m pip install --quiet $(FIND) torch==2.13.0
	.venv-latest/bin/python -m pip install --quiet --upgrade --upgrade-strategy eager -e '.[$(EXTRAS)]'
	.venv-latest/bin/python -m pip freeze > .venv-latest/versions.txt
	.venv-latest/bin/python -m pytest -q -n 2
	.venv-latest/bin/python scripts/smoke.py --workers 2 --python .venv-latest/bin/python

clean:
	rm -rf $(VENV) .venv-latest .venv-lock $(OUT) .pytest_cache

# ---- documentation: `make docs` builds the site (warnings are errors, the gallery runs); `make docs-check`
# builds it from a clean tree and checks it in headless Chromium (installs the Debian chromium when missing).
# The docs extra is in requirements.lock, so the one locked venv builds the site too.
DOCS_HTML  := docs/_build/html

.PHONY: docs docs-clean docs-check docs-figures
docs: $(STAMP)
	MPLBACKEND=agg $(PY) -m sphinx -b html -W --keep-going docs $(DOCS_HTML)

docs-clean:
	rm -rf docs/_build docs/gallery docs/api/generated docs/api/*.rst docs/sg_execution_times.rst

docs-check: docs-clean $(STAMP)
	command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	MPLBACKEND=agg $(PY) -m sphinx -b html -W --keep-going docs $(DOCS_HTML)
	$(PY) scripts/docs_browser_check.py $(DOCS_HTML) --screenshots docs/_build/screenshots

docs-figures: $(STAMP)   # re-run the experiments (--quick) whose figures the experiment pages show
	MPLBACKEND=agg $(PY) scripts/docs_experiment_figures.py
