# Two commands do all the set-up on a fresh machine (Python 3.11 and the package
# registries only):  `make run` runs the main job, `make test` runs the test suite.
#
# The venv is installed from requirements-lock.txt (exact versions of every package,
# the ones that made reports/; resolved with the extras test -- asr, dask, perceptual,
# pytest, ruff, wheel -- and docs), then headroom itself without dependencies, so a
# fresh machine gets the same numbers, runs the tests and builds the docs.
# pyproject.toml keeps the ranges the code supports;
# `make lock` re-resolves the lock within them (keeping its pins where still allowed;
# `make lock UPGRADE=1` moves every package to the newest allowed version), with uv
# in a throwaway venv.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LOCK   := requirements-lock.txt
# The Python and platform the lock is resolved for: those of the machine that made
# reports/ (some pins need Python >= 3.11.5).
LOCK_PYTHON   ?= 3.11.7
LOCK_PLATFORM ?= x86_64-unknown-linux-gnu
LOCKENV ?= /tmp/headroom-lockenv
UV_VERSION := 0.13.15

.PHONY: run test test-fast quick venv clean lock reports

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps -e '.[test,docs]'
	@# a dependency added to pyproject.toml but not yet to the lock fails here: make lock
	$(PY) -m pip check
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(PY) -m sim.run scenarios/two_speaker.yaml --out reports

# `make reports` regenerates every committed report under reports/ (hours on 2 cores;
# each part is its own target, e.g. `make reports-heads`). The lab sensitivity batch
# calibrates to the full study's reports/results.csv, so it runs after `make run`.
QUICK_RUNS := two_speaker two_speaker_cardioid two_speaker_lab two_speaker_anechoic
REPORTS := reports-head reports-design reports-baselines reports-polynomial reports-asr \
	reports-motion reports-robustness reports-variants reports-sensitivity reports-heads
.PHONY: $(REPORTS)

reports: run $(REPORTS)

reports-head: $(STAMP)
	$(PY) -m sim.head --out reports/head

reports-design: $(STAMP)
	$(PY) -m beamforming.design --method rlsfi_1d rlsfi_2d --look 90 90 --out reports/design

reports-baselines: $(STAMP)
	$(PY) -m sim.run scenarios/baselines.yaml --quick --out reports/baselines

reports-polynomial: $(STAMP)
	$(PY) -m sim.run scenarios/polynomial.yaml --quick --out reports/polynomial

# the full ASR study, one repetition (206 utterances per row; about 35 min on 2 cores)
reports-asr: $(STAMP)
	$(PY) -m sim.run scenarios/two_speaker_asr.yaml --repetitions 1 --out reports/asr

reports-motion: $(STAMP)
	$(PY) -m sim.run scenarios/nodding_head.yaml --quick --out reports/motion/nodding_head
	$(PY) -m sim.run scenarios/turning_head.yaml --quick --out reports/motion/turning_head
	$(PY) -m sim.run scenarios/walking_interferer.yaml --quick \
		--out reports/motion/walking_interferer

reports-robustness: $(STAMP)
	$(PY) -m sim.robustness scenarios/robustness.yaml --quick --out reports/robustness

# lab_variants.md reads the quick runs in out/<name>-quick/
reports-variants: $(STAMP)
	for s in $(QUICK_RUNS); do $(PY) -m sim.run scenarios/$$s.yaml --quick || exit 1; done
	$(PY) -m sim.study.variants --quick --out reports/lab_variants.md

reports-sensitivity: $(STAMP) run
	$(PY) -m sim.batch.sensitivity --report reports --full reports/results.csv

# the study's array on four heads, beside the study (quick runs: short speech; without
# --quick the full study four times). The BEM heads' tables are solved on the first run
# and cached: nao_like about 30 min on this 2-core machine; head_torso's 38 solves about
# 2.5 h and its table 8.3 min more (docs/bem_head.md)
reports-heads: $(STAMP)
	$(PY) -m sim.study.heads --quick --out reports --heads ears old_layout mesh_nao_like \
		mesh_head_torso

quick: $(STAMP)
	$(PY) -m sim.run scenarios/two_speaker.yaml --out out/quick --quick

test: $(STAMP)
	$(PY) -m pytest -q

# the suite without the tests marked slow (each over ~20 s on the 2-core reference
# machine: the wheel, the studies, the batches); `make test` runs them all
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

lock:
	rm -rf $(LOCKENV)
	$(PYTHON) -m venv $(LOCKENV)
	$(LOCKENV)/bin/pip install --quiet uv==$(UV_VERSION)
	$(LOCKENV)/bin/uv pip compile --quiet pyproject.toml --extra test --extra docs --extra bem --extra meshes \
		--python-version $(LOCK_PYTHON) --python-platform $(LOCK_PLATFORM) \
		$(if $(UPGRADE),--upgrade) -o $(LOCK)
	rm -rf $(LOCKENV)

# The cache (designs and RIRs, bounded by HEADROOM_CACHE_SIZE, default 2G) and the
# outputs of make quick go too; reports/ is committed and stays.
clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .cache/headroom out
