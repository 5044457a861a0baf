# Every target does its own set-up: a .venv with the package and its pinned dependencies.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
TIER ?= standard

.PHONY: venv browser test validate check report bench trade-precision trade-viscous lint list clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[dev]"
	$(BIN)/landslide-vv warm
	touch $(STAMP)

venv: $(STAMP)

# tests/test_report_browser.py drives the system Chromium headless (Playwright cannot download
# its own browser offline): installed here when missing and make runs as root, else the command
# is printed and that test fails saying the same.
browser:
	@command -v chromium >/dev/null || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing chromium (apt-get) for the report's browser test"; \
	    DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else \
	    echo "chromium is missing; install it with: sudo apt-get install -y chromium" >&2; \
	  fi; }

test: $(STAMP) browser
	$(BIN)/python -m pytest -q

validate: $(STAMP)
	$(BIN)/landslide-vv validate --tier $(TIER)
	@if [ "$(TIER)" != "smoke" ]; then $(BIN)/landslide-vv validate --tier smoke --no-report --no-stability --quiet; fi

# regression gate: smoke self-references and experiment thresholds (exit 1 on a regression)
check: $(STAMP)
	$(BIN)/landslide-vv check --tier smoke --require-all
	$(BIN)/landslide-vv check --tier $(TIER)

report: $(STAMP)
	$(BIN)/landslide-vv report

list: $(STAMP)
	$(BIN)/landslide-vv list

bench: $(STAMP)
	$(BIN)/python -m pytest benchmarks -q --benchmark-only --benchmark-disable-gc -p no:cacheprovider -o addopts=""
	$(BIN)/python -m benchmarks.throughput

# float32 against float64 storage (Numerics.precision): error and wall time of the column,
# Poiseuille and the Grilli slide (cut tank, to 0.32 s), in the report's trade section
trade-precision: $(STAMP)
	$(BIN)/landslide-vv trade poiseuille --name precision
	$(BIN)/landslide-vv trade stratified-column --name precision
	$(BIN)/landslide-vv trade grilli-submerged --name precision --tier standard \
	  --grid precision=float64,float32 --reference precision=float64 \
	  --set viscous_integrator=rkl2 --set x_end=1.2 --set t_end=0.32 --dx 0.008 0.004

# the three viscous integrators (explicit, rkl2, rkl2_merged) and the two splits of the split
# ones (rebalanced, strang): Poiseuille's error against the exact profile, and the Grilli slide
# (cut tank, to 0.32 s) against the rebalanced rkl2 run at 4 mm
trade-viscous: $(STAMP)
	$(BIN)/landslide-vv trade poiseuille --name viscous-integrator \
	  --grid viscous_integrator=explicit,rkl2,rkl2_merged --grid viscous_split=rebalanced,strang \
	  --reference viscous_integrator=explicit --reference viscous_split=rebalanced
	$(BIN)/landslide-vv trade grilli-submerged --name viscous-integrator --tier standard \
	  --grid viscous_integrator=rkl2,rkl2_merged --grid viscous_split=rebalanced,strang \
	  --reference viscous_integrator=rkl2 --reference viscous_split=rebalanced \
	  --set x_end=1.2 --set t_end=0.32 --dx 0.008 0.004

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) reports/site reports/runs .pytest_cache .benchmarks
