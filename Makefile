# tgear: the whole set-up is `make demo` or `make test` on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tgear-installed

.PHONY: demo test test-all bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,dashboard]"
	command -v chromium >/dev/null || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) \
		|| echo "chromium not installed: tests/test_browser.py will skip"
	touch $(STAMP)

demo: $(STAMP)
	TI_SKIP_VERSION_CHECK=ON $(VENV)/bin/tgear demo

# the fast tiers (unit, integration)
test: $(STAMP)
	TI_SKIP_VERSION_CHECK=ON $(PY) -m pytest -q -m "not system"

# every tier, the system tests (browser, notebooks, Dask, soak, bench, paper, slow) too
test-all: $(STAMP)
	TI_SKIP_VERSION_CHECK=ON $(PY) -m pytest -q

bench: $(STAMP)
	TI_SKIP_VERSION_CHECK=ON $(VENV)/bin/tgear bench --json bench.json

clean:
	rm -rf $(VENV) build *.egg-info
