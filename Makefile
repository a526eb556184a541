# armtrack: the README's two commands are `make reports` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
DEMO := data/demo

.PHONY: reports test bench demo lint clean

# the package's bytecode compiled too, as pip compiles the installed ones (an editable
# install has none; where PYTHONDONTWRITEBYTECODE is set, every run would compile it)
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	$(PY) -m compileall -q armtrack
	touch $@

$(DEMO)/participants.tsv: | $(VENV)/.installed
	$(VENV)/bin/armtrack simulate --demo $(DEMO)

demo: $(DEMO)/participants.tsv

reports: $(VENV)/.installed demo
	$(VENV)/bin/armtrack report --all --data $(DEMO) --out reports --jobs 2
	$(VENV)/bin/armtrack paper-tables --data $(DEMO) --out reports/paper_tables.md --overwrite

test: $(VENV)/.installed
	$(PY) -m pytest -q

# qmt too (the bench extra): the benchmarks measure its estimators in armtrack's place
bench: $(VENV)/.installed
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) tests/bench/run_benchmarks.py --out reports/benchmarks.md

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check armtrack tests notebooks
	$(VENV)/bin/lint-imports --no-cache

clean:
	rm -rf $(VENV) $(DEMO) reports/subjects reports/index.html reports/summary_tables.* reports/summary_agreement.tsv reports/summary_tracking.tsv reports/summary_range_of_motion.tsv
