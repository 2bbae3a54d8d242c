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

.PHONY: help venv test lint report bench bench-openpnm soak rod plate joule-rod notch torsion stability bus-bar ring \
        joule-rod-coupled fin notch-coupled contact two-metal-plate clean

help:
	@echo "make report   run every validation case at its default sweep, write reports/"
	@echo "make test     run the test suite (small domains, a few minutes on 2 cores)"
	@echo "make rod      uniform-field rod sweep (paper section 3.1, table III)"
	@echo "make plate    non-uniform field in a plate vs FEM (paper 3.2, fig. 9)"
	@echo "make joule-rod  Joule heating of the rod vs theory (paper 3.3, fig. 11)"
	@echo "make notch    constriction: resistance, notch temperature, profiles vs FEM (paper 3.3, figs. 12-14)"
	@echo "make torsion  pin torsion: cracks raise the resistance (paper 4, fig. 16)"
	@echo "make stability  explicit/implicit steps past the stability limit, tiny domains, extreme resistivity"
	@echo "make bus-bar  a CAD part from STEP: a U-shaped bus bar (non-convex) vs FEM"
	@echo "make ring     a curved CAD solid: a quarter torus vs its closed form"
	@echo "make joule-rod-coupled  rho_e(T): the rod voltage- and current-driven vs closed forms"
	@echo "make fin      a Joule-heated fin: ends held, side cooled (convection), steady and transient vs FEM"
	@echo "make notch-coupled  the notch with rho_e(T) vs the coupled FEM, and what constant properties miss"
	@echo "make contact  copper against steel end to end: contact resistance and conductance vs closed forms"
	@echo "make two-metal-plate  a steel plate with a copper insert: two metals along a curved interface vs FEM"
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
	$(PY) -m ruff check solvers materials geometry dem fem_reference cases tests benchmarks examples

rod plate joule-rod notch torsion stability bus-bar ring joule-rod-coupled fin notch-coupled contact \
two-metal-plate: $(STAMP)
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
