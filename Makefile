# runway-sitl — every target creates the virtual environment it needs.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Debian packages the renderer (EGL + Mesa llvmpipe) and the video checks (ffprobe) need.
SYSTEM_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
SCENARIO ?= default
OUT ?= runs/$(SCENARIO)
SWEEPS_OUT ?= runs/sweeps
RESULTS ?= docs/results

.PHONY: setup sysdeps run test test-slow bench lint clean train-edges eval-edges paper paper-tables paper-tables-roi paper-tables-robust paper-references paper-pitch wheel vendor-data vendor-coast

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory sysdeps
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,cluster]'
	$(PY) -m pip install -q --no-deps MAVProxy==1.8.75  # see pyproject.toml: its deps break cv2
	$(PY) -c "import cv2; cv2.ximgproc" || { echo "cv2 lacks ximgproc: opencv-python displaced opencv-contrib-python-headless" >&2; exit 1; }
	@touch $(STAMP)

setup: $(STAMP)

# Installs the system packages only where they are missing (needs root, as on CI and dev machines).
sysdeps:
	@missing=""; for p in $(SYSTEM_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else echo "run as root or install:$$missing" >&2; exit 1; fi; \
	fi

# The main job: the default scenario, closed loop (camera, vision, decision, landing), about two
# minutes on 2 cores; prints the decision and the outcome, writes $(OUT)/ with the overlay video and report.
run: $(STAMP)
	$(VENV)/bin/runway-sitl run $(SCENARIO) --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) -m bench

# Renders runway scenes and trains a Structured Forests model in the shipped model's configuration
# (1,440 frames, 8 trees, 80,000 patches a tree; about 12 min on 2 fast cores, about 3 h on slow ones),
# on today's scenes. docs/results/edges/README.md: the shipped model, and a retrained candidate not shipped.
train-edges: $(STAMP)
	$(VENV)/bin/runway-sitl train-edges --out vision/models/sf_runway.yml.gz

# Held-out airports, per weather class, ours against Canny; writes docs/results/edges/.
eval-edges: $(STAMP)
	$(VENV)/bin/runway-sitl eval-edges --model vision/models/sf_runway.yml.gz --out docs/results/edges

# The paper's tables and figures, reproduced: each runs its shipped sweep (scenarios/sweeps/paper-*.yaml;
# finished runs are kept in runs/sweeps/ and skipped on a rerun) and writes the report, its tables
# (tables.md) and scores (metrics.json) to docs/results/<name>/. A run whose criteria fail (exit 1) is
# a result; bad input (2) or an internal error of the rig (3) stops here. paper-tables-robust is ours,
# not the paper's: paper-tables with the RoI stage's options for fog, rain and night switched on.
WORKERS ?= 2
paper-tables paper-tables-roi paper-tables-robust paper-references paper-pitch: $(STAMP)
	$(VENV)/bin/runway-sitl sweep $@ --workers $(WORKERS) --out $(SWEEPS_OUT)/$@ || test $$? -eq 1
	$(VENV)/bin/runway-sitl report $(SWEEPS_OUT)/$@ --out $(RESULTS)/$@

paper: paper-tables paper-tables-roi paper-references paper-pitch

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# A wheel of the package (data, scenarios, missions, aircraft and edge model inside) in dist/.
wheel: $(STAMP)
	$(PY) -m pip wheel --no-deps -w dist .

# Re-vendor the runway tables from a folder holding OurAirports' CSV and LARD's JSON (DATA=...).
DATA ?= ../shared/data
vendor-data: $(STAMP)
	$(PY) tools/vendor_runway_data.py $(DATA)

# Re-vendor the coast table (airports with the sea within 12 km, for scene.water: auto) from the
# vendored runway table and the GSHHG mask (roaring-landmask); a few minutes on one core.
vendor-coast: $(STAMP)
	$(PY) tools/vendor_coast_table.py

clean:
	rm -rf $(VENV) runs .pytest_cache dist build
