# Two commands do all the set-up on a fresh machine (Python 3.11 and the package
# registries only):  `make run` runs the main job, `make test` runs the test suite.
#
# The venv is installed from requirements-lock.txt (exact versions of every package,
# the ones that made reports/), then headroom itself without dependencies, so a fresh
# machine gets the same numbers. pyproject.toml keeps the ranges the code supports;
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

.PHONY: run test quick venv clean lock

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps -e '.[test]'
	@# a dependency added to pyproject.toml but not yet to the lock fails here: make lock
	$(PY) -m pip check
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(PY) -m sim.run scenarios/two_speaker.yaml --out reports

quick: $(STAMP)
	$(PY) -m sim.run scenarios/two_speaker.yaml --out out/quick --quick

test: $(STAMP)
	$(PY) -m pytest -q

lock:
	rm -rf $(LOCKENV)
	$(PYTHON) -m venv $(LOCKENV)
	$(LOCKENV)/bin/pip install --quiet uv==$(UV_VERSION)
	$(LOCKENV)/bin/uv pip compile --quiet pyproject.toml --extra test \
		--python-version $(LOCK_PYTHON) --python-platform $(LOCK_PLATFORM) \
		$(if $(UPGRADE),--upgrade) -o $(LOCK)
	rm -rf $(LOCKENV)

# The cache (designs and RIRs, bounded by HEADROOM_CACHE_SIZE, default 2G) and the
# outputs of make quick go too; reports/ is committed and stays.
clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .cache/headroom out
