# stridemap — every target makes its own virtual environment (.venv) from pyproject.toml.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: demo test test-fast docs derive figures reproduction control studies walker runner monopod massive replica robot bench clean

$(STAMP): pyproject.toml examples/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	$(PY) -m pip install --quiet -e ./examples
	touch $(STAMP)

## the main job: the Fig. 3.10 fixed-point solve of Scout II from the thesis's guess
demo: $(STAMP)
	$(VENV)/bin/stridemap solve scout2 --touchdown-deg 16 12 --guess 0.38,0,1.4,2.0944

## the whole test suite, slow tests included (this is what CI runs), on one pytest-xdist worker per core;
## modules with module-scoped fixtures stay on one worker (tests/conftest.py). `make test XDIST=` runs it serially
XDIST ?= -n auto --dist loadgroup --no-loadscope-reorder
test: $(STAMP)
	$(PY) -m pytest -q $(XDIST)

test-fast: $(STAMP)
	$(PY) -m pytest -q $(XDIST) -m "not slow"

## the documentation site into build/site (open build/site/index.html); warnings are errors
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir build/site

## regenerate generated/ from the built-in template files derive/templates/*.py (sympy), then
## examples/generated/ from examples/templates/; byte-identical when nothing changed
derive: $(STAMP)
	$(PY) -m stridemap.derive --templates derive/templates --out generated
	for t in examples/templates/*.py; do $(VENV)/bin/stridemap derive $$t --out examples/generated || exit 1; done

figures: $(STAMP)
	$(PY) -m stridemap.thesis.figures --out figures

reproduction: $(STAMP)
	$(PY) docs/make_reproduction.py

## docs/control.md and docs/figures/control/: controllers, closed-loop eigenvalues, basins, rough ground
control: $(STAMP)
	$(PY) docs/make_control.py

## docs/studies.md and docs/figures/studies/: stability atlas, k / j / L studies, pronk vs bound;
## sweeps into resumable zarr stores under build/studies (about 15 min of CPU)
studies: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_studies.py

## docs/walker.md and docs/figures/walker/: the bipedal spring-mass walker (Geyer et al. 2006)
walker: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_walker.py

## docs/runner.md and docs/figures/runner/: the bipedal spring-mass runner, the stable window at 5 m/s
## against Seyfarth et al. (2002) (about a minute of CPU)
runner: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_runner.py

## docs/robot.md and docs/figures/robot/: the controlled Scout II robot vs the template (~3 min of CPU)
robot: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_robot.py

## benchmarks against the scipy peer (benchmarks/run.py), sweep throughput (benchmarks/sweep_bench.py,
## sweep_speed.py), then the controlled robot's two integrators (benchmarks/robot_integrators.py) and its
## compiled map (benchmarks/robot_compiled.py)
bench: $(STAMP)
	$(PY) benchmarks/run.py
	$(PY) benchmarks/sweep_bench.py
	$(PY) benchmarks/sweep_speed.py
	$(PY) benchmarks/robot_integrators.py
	$(PY) benchmarks/robot_compiled.py

## docs/monopod.md and docs/figures/monopod/: the monopod example template (seconds)
monopod: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_monopod.py

## docs/massive.md and docs/figures/massive/: the hopper whose leg has mass (impacts, the massless limit; seconds)
massive: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_massive.py

## docs/replica.md: the Scout II Working Model replica, bounding on legs with mass (about ten minutes)
replica: $(STAMP)
	MPLBACKEND=Agg $(PY) docs/make_replica.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache
