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

.PHONY: help venv test lint report bench bench-openpnm soak clean $(CASES)

help:
	@echo "make report   run every validation case at its default sweep, write reports/"
	@echo "make test     run the test suite (small domains, a few minutes on 2 cores)"
	@python3 -m cases.registry help
	@echo "make bench    stage timings and the OpenPNM comparison, writes reports/bench/"
	@echo "make bench-openpnm  our network solve beside OpenPNM's (own venv .venv-bench, from PyPI)"
	@echo "make soak     a 200-point sweep killed 16 times and resumed, against an uninterrupted run (reports/soak/)"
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
	$(PY) -m ruff check common solvers materials geometry dem fem_reference workbench cases tests benchmarks examples

$(CASES): $(STAMP)
	$(PY) -m cases run $@ --jobs $(JOBS)

report: $(STAMP)
	$(PY) -m cases report --jobs $(JOBS)

bench: $(STAMP)
	$(PY) -m benchmarks.openpnm_compare
	$(PY) -m benchmarks.run --sizes $(BENCH_SIZES)
	$(PY) -m benchmarks.torsion --sizes $(TORSION_SIZES)
	$(PY) -m benchmarks.cad --sizes 5000,20000
	$(PY) -m benchmarks.hugepages

bench-openpnm: $(STAMP)
	$(PY) -m benchmarks.openpnm_compare

soak: $(STAMP)
	$(PY) -m benchmarks.soak

clean:
	rm -rf .venv .pytest_cache build *.egg-info
