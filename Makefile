# Two commands: `make run` (set-up if needed, then the main job) and
# `make test` (set-up if needed, then the whole test suite). Set-up creates
# .venv/ with every Python dependency pinned and builds the plugin into build/:
# no system package, no root. `make test` also installs the few Debian packages
# that only tests use (system-packages.txt: ffprobe, chromium, Slurm; root or
# sudo); `make test-core` runs every test that needs none of them.

PYTHON3 ?= python3
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
PLUGIN  := build/rarefiedplugin.so
SEED_OFFSET ?= 0
# make run's folder; another block of seeds (SEED_OFFSET=K) gets a folder of its own
OUT     ?= $(if $(filter-out 0,$(SEED_OFFSET)),OUT-seeds$(SEED_OFFSET),OUT)
PYTEST_ARGS ?=

.PHONY: all setup test-packages run test test-core clean

all: setup

setup: $(STAMP) $(PLUGIN)

# the Debian packages only tests use (system-packages.txt: ffprobe, chromium, slurm, munge):
# apt-get only if one is missing
test-packages:
	@tools/system-packages.sh

$(STAMP): requirements.txt requirements.lock pyproject.toml
	test -x $(PY) || $(PYTHON3) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements.txt -c requirements.lock
	$(VENV)/bin/pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps -e .
	touch $@

$(PLUGIN): $(STAMP) CMakeLists.txt cmake/RarefiedLAMMPS.cmake $(wildcard src_fix/*.cpp src_fix/*.h)
	cmake -S . -B build -DPython_EXECUTABLE=$(abspath $(PY)) -DCMAKE_BUILD_TYPE=Release > build.log 2>&1 || (cat build.log; exit 1)
	cmake --build build -j 2 >> build.log 2>&1 || (cat build.log; exit 1)
	@echo "built $(PLUGIN)"

# the paper's 20 cases (scenes/paper.toml) with the exact preset (the paper's springs,
# every contact resolved inside the step by fix nve/subcycle) under the protocol
# decisive (510 runs: 10 seeds per case and more where a finding needs them; doc/protocol.md);
# SEED_OFFSET=K shifts every seed by K (another block of seeds, into OUT-seedsK); cached:
# a second `make run` (or one after an interruption) computes only the missing cases
run: setup
	$(PY) -m workflow run scenes/paper.toml --preset exact --protocol decisive --seed-offset $(SEED_OFFSET) --out $(OUT)
	$(PY) -m report $(OUT)
	@echo "results: $(OUT)/<case_id>/ (walls.csv, summary.json, analysis.json, dump.lammpstrj), $(OUT)/summary.csv, $(OUT)/analysis.csv"
	@echo "report:  $(OUT)/report.md, $(OUT)/report.html, $(OUT)/findings.csv, figures $(OUT)/fig2_pressure.png ... fig5_delta_p.png"
	@echo "videos:  $(OUT)/CE0.03_CI0_seed$$((1 + $(SEED_OFFSET)))/video.mp4, $(OUT)/CE0.05_CI0.5_seed$$((1 + $(SEED_OFFSET)))/video.mp4 (scenes/paper.toml, outputs.video)"

test: setup test-packages
	$(PY) -m pytest $(PYTEST_ARGS)

# every test that needs no system package and no service (not the slurm and system markers)
test-core: setup
	$(PY) -m pytest -m "not slurm and not system" $(PYTEST_ARGS)

clean:
	rm -rf build build.log
