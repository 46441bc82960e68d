# Pipeline: derive/ (SymPy: field -> energies -> Lagrange) -> generated/ (C) -> runtime/ (cffi, simulation)
PY ?= python3

.PHONY: derive build test bench run paper docs clean-cache

derive:          ## regenerate generated/ from the symbolic derivation
	$(PY) -m derive generated

build:           ## compile the kernels the shipped scenes run into the cache
	$(PY) -m runtime.cli.prebuild

test:            ## the test suite (what CI runs, inside the project venv: sh tools/test.sh)
	$(PY) -m pytest -q

bench:           ## benchmarks (PyDy baseline: pip install -e .[bench]) -> benchmarks/results.json, docs/benchmarks.md
	$(PY) benchmarks/run.py

paper:           ## the paper's tables and figures beside its values: out/paper/report.md, copied to docs/paper.md
	$(PY) -m runtime paper --out out/paper --docs docs/paper.md

docs:            ## the API reference from the public docstrings (pip install -e .[docs]) -> out/docs/html/index.html
	$(PY) -m sphinx -b html -W --keep-going -E -q docs/api out/docs/html

run:             ## the main job: paper's torque-pulse case, hoc model
	$(PY) -m runtime run scenes/torque60_hoc.toml

clean-cache:     ## remove compiled kernels (same as `rotplate cache clear`)
	$(PY) -m runtime cache clear
