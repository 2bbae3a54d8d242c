# demfem: every target creates .venv and installs the project into it when missing.
PY      := .venv/bin/python
STAMP   := .venv/.installed
JOBS    ?= 2
TORSION_SIZES ?= 5000
BENCH_SIZES ?= 5000,20000,200000,1000000  # the million is packed once (~12-20 min here), then cached
# numpy's transparent-huge-page advice off: where the kernel's THP defrag policy is "madvise" and no huge
# page is free (this machine), each first touch of an array >= 4 MB stalls in a compaction: a fresh 100 MB
# array 0.9 s instead of 0.05 s (reports/bench/hugepages.md). A value set by the caller is kept.
export NUMPY_MADVISE_HUGEPAGE ?= 0

# the built-in cases, one target each, from the one registry (cases/registry.py; the system Python reads it)
CASES   := $(shell python3 -m cases.registry names)

.PHONY: help venv test lint report score models bench bench-openpnm soak fuzz clean $(CASES)

help:
	@echo "make report   run every validation case at its default sweep, write reports/"
	@echo "make test     run the test suite (small domains, a few minutes on 2 cores)"
	@python3 -m cases.registry help
	@echo "make score   MODEL=name: score a model on the standard battery (SCORE=--quick; SCORE= for the full one)"
	@echo "make models   every model (the built-in two, the published laws of laws/) scored side by side: reports/models/"
	@echo "make bench    stage timings and the OpenPNM comparison, writes reports/bench/"
	@echo "make bench-openpnm  our network solve beside OpenPNM's (own venv .venv-bench, from PyPI)"
	@echo "make soak     a 200-point sweep killed 16 times and resumed, against an uninterrupted run (reports/soak/)"
	@echo "make fuzz     400 mutated scene files, each refused before any work or run to the end (FUZZ_EXAMPLES=n)"
	@echo "make lint     ruff"

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n $(JOBS) -q

lint: $(STAMP)
	$(PY) -m ruff check common solvers materials geometry dem fem_reference workbench cases laws tests benchmarks examples

$(CASES): $(STAMP)
	$(PY) -m cases run $@ --jobs $(JOBS)

report: $(STAMP)
	$(PY) -m cases report --jobs $(JOBS)

# the scorecard of a conductance model (docs/scorecard.md): reports/score/<model>/scorecard.md
MODEL ?= dem-laguerre
SCORE ?= --quick
score: $(STAMP)
	$(PY) -m cases score $(MODEL) $(SCORE) --jobs $(JOBS)

# every conductance model's quick scorecard side by side (docs/laws.md): reports/models/README.md
models: $(STAMP)
	$(PY) -m laws.compare --run --jobs $(JOBS)

bench: $(STAMP)
	$(PY) -m benchmarks.openpnm_compare
	$(PY) -m benchmarks.run --sizes $(BENCH_SIZES)
	$(PY) -m benchmarks.torsion --sizes $(TORSION_SIZES)
	$(PY) -m benchmarks.cad --sizes 1000,5000,20000
	$(PY) -m benchmarks.hugepages

bench-openpnm: $(STAMP)
	$(PY) -m benchmarks.openpnm_compare

soak: $(STAMP)
	$(PY) -m benchmarks.soak

FUZZ_EXAMPLES ?= 400
fuzz: $(STAMP)
	FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) tests/test_fuzz_scenes.py

clean:
	rm -rf .venv .pytest_cache build *.egg-info
