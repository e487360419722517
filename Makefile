# Two entry points: `make demo` and `make test`. Each creates .venv on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: demo test bench docs clean chromium

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.demo-installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install -e .
	touch $@

$(VENV)/.test-installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install -e '.[test]'
	touch $@

$(VENV)/.docs-installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install -e '.[docs]'
	touch $@

$(VENV)/.bench-installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install -e '.[test,bench]'
	touch $@

demo: $(VENV)/.demo-installed
	$(BIN)/robodyn demo

# Debian's chromium for the viewer's browser tests: started in the background before the pip install
# (root and apt-get only; elsewhere the browser tests are skipped); tests/test_viewer.py waits for it.
chromium:
	@sh tools/chromium.sh start

test: chromium $(VENV)/.test-installed
	$(BIN)/python -m pytest -q

bench: $(VENV)/.bench-installed
	$(BIN)/python benchmarks/dynamics.py
	$(BIN)/python benchmarks/simulate.py

# The documentation site (mkdocs.yml, pages under docs/) into site/; warnings are errors.
docs: $(VENV)/.docs-installed
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict -d site

clean:
	rm -rf $(VENV)
