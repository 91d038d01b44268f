# One command each for a newcomer: `make demo` runs the paper's crater scene, `make test` the tests.
# Both install what is missing first: Debian packages (apt-get), then this project into a
# virtual environment made from Debian's interpreter that sees the system site-packages.
PY_SYS  := /usr/bin/python3
VENV    := .venv
PY      := $(VENV)/bin/python
DEBS    := python3-dolfinx python3-gmsh python3-meshio python3-numba python3-numpy \
           python3-mpi4py python3-pytest python3-matplotlib python3-tqdm python3-scipy \
           python3-venv python3-pip python3-flake8 python3-hypothesis python3-pytest-xdist \
           openmpi-bin
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
DEMO_SCENE ?= $(if $(wildcard scenes/dr_crater.toml),scenes/dr_crater.toml,scenes/pounder_sph.toml)
DEMO_OUT   ?= runs/demo

.PHONY: deps install demo lint test test-long benchmarks clean

deps: .deps.stamp
.deps.stamp:
	@if ! $(PY_SYS) -c "import dolfinx, gmsh, meshio, numba, mpi4py, pytest, matplotlib, tqdm, scipy, flake8, hypothesis, xdist" 2>/dev/null \
	   || ! command -v mpirun >/dev/null; then \
	  echo "installing Debian packages: $(DEBS)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(DEBS); \
	fi
	@touch $@

install: deps $(VENV)/.installed
$(VENV)/.installed: pyproject.toml
	$(PY_SYS) -m venv --system-site-packages $(VENV)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $@

demo: install
	$(VENV)/bin/crater run $(DEMO_SCENE) -o $(DEMO_OUT) --overwrite

lint: install
	$(PY) -m flake8 core coupling sph fem meshes tests benchmarks

# the tests in one worker per core (a test file stays on one worker: its module fixtures
# are built once), each with one numba thread so that the workers do not oversubscribe
TEST_WORKERS ?= auto
test: lint
	NUMBA_NUM_THREADS=1 $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-long: install
	$(PY) -m pytest -q -m long

benchmarks: install
	$(PY) benchmarks/sph_throughput.py

clean:
	rm -rf $(VENV) .deps.stamp runs
