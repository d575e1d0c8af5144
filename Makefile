# standoff_mj: `make demo` and `make test` set everything up on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: readme-images scenario-keys docs demo test validate validate-vision validate-audit validate-coop-street validate-fleet bench lint format clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# The numba kernels are built into their cache at install (~10 s once), so the first run
# of a fresh checkout starts warm (issue #29; benchmarks/cold_start.py).
$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install -q -e '.[test,ray]'
	$(BIN)/python -m standoff_mj.jit
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/standoff-mj demo

# One pytest worker per core (CI: 2); --dist loadfile keeps a file's tests on one worker so
# its module fixtures (shared rollouts) are built once. TEST_JOBS=0 runs in this process.
TEST_JOBS ?= auto
# Tests marked "validate" (acceptance-length runs, each with a smaller one beside it) run in
# make validate: make test stays under CI's 10 minutes on 2 cores.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "not validate"

# Issue #12 consistency: 30 seeds per realistic preset (long: ~1 h on 2 cores), then the
# issue #15 rendered-detector runs (validate-vision), issue #26's street presets on 20 seeds
# (model detector; again with each seed drawing its own street, starts and traffic), the
# vision audit's seven cases on both finders (validate-audit), then issue #23's
# coop-street-real on three seeds (validate-coop-street), then issue #27's fault campaign (validate-faults).
validate: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) --dist loadfile -m validate || status=1; \
	for p in paper-2d-static-real paper-2d-moving-real paper-3d-real; do \
		$(BIN)/python -m standoff_mj.app.consistency $$p --seeds 30 --workers 2 || status=1; \
	done; \
	$(BIN)/python validation/vision.py || status=1; \
	$(BIN)/python validation/street_seeds.py --seeds 20 || status=1; \
	$(BIN)/python validation/street_seeds.py --seeds 20 --geometry || status=1; \
	$(BIN)/python validation/audit_cases.py --finders colour,learned || status=1; \
	$(BIN)/python validation/learned_detector.py || status=1; \
	$(BIN)/python validation/coop_street.py || status=1; \
	$(BIN)/python validation/faults.py --seeds 3 || status=1; \
	$(BIN)/python validation/power.py || status=1; \
	exit $${status:-0}

# Issue #27: every fault preset on seeds 0-2, scored (docs/faults.md); ~3 min on 2 cores.
validate-faults: $(STAMP)
	$(BIN)/python validation/faults.py --seeds 3

# Issue #23: coop-street-real (everything at once) on seeds 0, 1, 2; ~12 min on 2 cores.
validate-coop-street: $(STAMP)
	$(BIN)/python validation/coop_street.py

# Issue #15: occluded-street, lost-and-found, paper-2d-moving on the rendered detector, each
# checked (converged, standoff RMS, reacquisition, no look-alike); ~5 min on 2 cores.
validate-vision: $(STAMP)
	$(BIN)/python validation/vision.py

# Issue #26: the vision audit's seven cases flown to the end, rendered, on the colour and the
# learned finder (~15 min on 2 cores), and the learned finder's held-out precision / recall.
validate-audit: $(STAMP)
	$(BIN)/python validation/audit_cases.py --finders colour,learned
	$(BIN)/python validation/learned_detector.py

# The README's images are copies of make demo's files (tools/readme_images.py maps each).
readme-images: $(STAMP)
	$(BIN)/python tools/readme_images.py

# docs/scenario-keys.md: the table of every scenario key, from the fields' declarations.
scenario-keys: $(STAMP)
	$(BIN)/python -m standoff_mj.config.keys

# The docs site (mkdocs.yml) into site/: the key table regenerated from the declarations
# first, then a strict build (a broken link, anchor or reference fails). tests/test_docs.py.
docs: $(STAMP)
	$(BIN)/python -m standoff_mj.config.keys
	$(BIN)/python -m mkdocs build --strict

bench: $(STAMP)
	$(BIN)/python -m benchmarks

validate-fleet: $(STAMP)  # the 20-seed fusion sweep of docs/cooperative.md (~10 min on 2 cores)
	$(BIN)/python validation/fleet_fusion.py --seeds 20

lint: $(STAMP)
	$(BIN)/ruff check standoff_mj tests benchmarks examples validation tools
	$(BIN)/ruff format --check standoff_mj tests benchmarks examples validation tools

format: $(STAMP)
	$(BIN)/ruff format standoff_mj tests benchmarks examples validation tools
	$(BIN)/ruff check --fix standoff_mj tests benchmarks examples validation tools

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
