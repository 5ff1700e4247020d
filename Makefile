# Set-up and checks for bridge_monitor. Needs only Python 3.10-3.13 with venv (no ROS install).
#   make test   create/update .venv from requirements/lock.txt, then ruff, mypy and pytest (every test,
#               TEST_WORKERS pytest-xdist workers, default 3; TEST_WORKERS=0 runs them in one process)
#   make check  the quick tier for everyday work: ruff, mypy and the tests without DDS, a browser or
#               the `slow` marker, CHECK_WORKERS workers, default 2 (make test before a merge)
#   make bench  the benchmarks behind docs/measured_figures.md (quick; BENCH_FULL=1 full), written into it
#   make demo   same set-up, then the main job (python -m bridge_monitor.ros.demo; DEMO_ARGS=--hold keeps it up)
#   make fuzz   coverage-guided fuzzing (atheris, CPython 3.11-3.13) of every decoder and loader,
#               FUZZ_SECONDS per target (default 60), FUZZ_TARGETS to choose some (default all);
#               findings in build/fuzz/<target>/, see docs/reliability.md. Not part of make test,
#               which replays the kept corpus (fuzz/corpus/) instead.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --require-virtualenv --disable-pip-version-check
PIP_VERSION := 26.3
LOCK := requirements/lock.txt
# .venv is rebuilt from scratch when the lock changes, and the project reinstalled when its set-up changes.
LOCK_STAMP := $(VENV)/.lock-installed
PROJECT_STAMP := $(VENV)/.project-installed

.PHONY: all venv test check lint typecheck demo bench fuzz lock clean docs
all: test

venv: $(PROJECT_STAMP)

$(LOCK_STAMP): $(LOCK)
	@$(PYTHON) -c 'import sys, venv, ensurepip; sys.exit(not (3, 10) <= sys.version_info[:2] <= (3, 13))' 2>/dev/null \
	  || { echo "make: PYTHON=$(PYTHON) must be CPython 3.10-3.13 with venv (Debian/Ubuntu: apt-get install python3-venv)" >&2; exit 2; }
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet pip==$(PIP_VERSION)
	$(PIP) install -r $(LOCK)
	touch $@

# Editable install: console scripts land in .venv/bin; source edits need no reinstall.
$(PROJECT_STAMP): $(LOCK_STAMP) setup.py setup.cfg
	$(PIP) install --no-deps --no-build-isolation -e .
	$(PIP) check
	touch $@

lint: venv
	$(VENV)/bin/ruff check .

typecheck: venv
	$(VENV)/bin/mypy

# pytest-xdist: each worker is a process with its own ROS domain (test/conftest.py); --dist loadgroup keeps
# the tests of one xdist_group (heavy live graphs, docs/setup.md) on one worker, one after the other.
# Three workers on two cores for the whole suite: the live tests wait on real-time streams much of the time, so a
# third worker fills the idle CPU (pytest 13 min 24 s against 15 min 24 s in one clone, docs/measured_figures.md);
# the quick tier only computes, and two workers are faster there (2 min 23 s against 2 min 43 s).
TEST_WORKERS ?= 3
CHECK_WORKERS ?= 2
PARALLEL := -n $(TEST_WORKERS) --dist loadgroup
QUICK := not ros and not browser and not slow

# Runs pytest even when ruff or mypy (mypy.ini: the whole package) fails, so one run reports all three;
# fails if any fails (pytest's code first, so 5, no tests collected, fails too).
test: venv
	$(VENV)/bin/ruff check .; lint=$$?; $(VENV)/bin/mypy; types=$$?; $(PY) -m pytest $(PARALLEL); tests=$$?; \
	  [ $$tests -eq 0 ] || exit $$tests; [ $$lint -eq 0 ] || exit $$lint; exit $$types

check: venv
	$(VENV)/bin/ruff check .; lint=$$?; $(VENV)/bin/mypy; types=$$?; $(PY) -m pytest -n $(CHECK_WORKERS) --dist loadgroup -m "$(QUICK)"; \
	  tests=$$?; [ $$tests -eq 0 ] || exit $$tests; [ $$lint -eq 0 ] || exit $$lint; exit $$types

docs: venv  # the generated docs: docs/scenario.md's key table, docs/cli.md's reference, docs/architecture.md's module tree
	$(PY) test/support/scenario_doc.py --write
	$(PY) test/support/cli_doc.py --write
	$(PY) test/support/layout.py --write

demo: venv
	$(PY) -m bridge_monitor.ros.demo $(DEMO_ARGS)

# The benchmarks behind docs/measured_figures.md, quick settings (a few minutes on 2 cores; BENCH_FULL=1: the
# full ones, live DDS included), their output written into its generated section (bench/run_all.py).
# bench/live_under_load.py is a test of the tests (five runs of the live suite under load), run by hand.
bench: venv
	$(PY) bench/run_all.py $(if $(filter-out 0,$(BENCH_FULL)),--full)

FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
fuzz: venv
	$(PY) fuzz/run.py --seconds $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# Re-resolve the pins from requirements/dev.txt in a throw-away venv. Run it with the oldest supported
# Python (e.g. make lock PYTHON=python3.10) so the lock installs on every supported version.
LOCK_HEADER1 := \# Exact versions of every dependency (runtime + dev, transitive included), minus pip and the project.
LOCK_HEADER2 := \# Resolved on CPython 3.10 (the oldest supported) so one lock serves 3.10-3.13. Regenerate: make lock.
# pip freeze minus pip and the egg-info records nested inside the ROS wheels (not installable by those names),
# plus the old lock's pins with an environment marker (atheris: no wheel for 3.10, so not installed there).
FREEZE := import importlib.metadata as m, pathlib; \
  d = {x.metadata['Name'].lower(): x.metadata['Name'] + '==' + x.version for x in m.distributions() \
       if x.read_text('INSTALLER') and x.metadata['Name'].lower() != 'pip'}; \
  d |= {x.split('==')[0].lower(): x for x in pathlib.Path('$(LOCK)').read_text().splitlines() \
        if ';' in x and x[:1].isalnum()}; \
  print(chr(10).join(d[k] for k in sorted(d)))

lock:
	rm -rf build/lockvenv
	$(PYTHON) -m venv build/lockvenv
	build/lockvenv/bin/python -m pip install --quiet --disable-pip-version-check pip==$(PIP_VERSION)
	build/lockvenv/bin/python -m pip install --disable-pip-version-check -r requirements/dev.txt
	{ echo "$(LOCK_HEADER1)"; echo "$(LOCK_HEADER2)"; build/lockvenv/bin/python -c "$(FREEZE)"; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf build/lockvenv

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
