# powderdamp: `make run` (set up, then the default study) and `make test` (every test).
# Both create .venv at the repository root with the package installed when it is missing.

PYTHON  ?= python3
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.powderdamp-installed
SOURCES := $(shell find crates python -name '*.rs' -o -name '*.py' -o -name '*.pyi' -o -name 'Cargo.toml' 2>/dev/null) pyproject.toml Cargo.toml Cargo.lock
RUN_DIR ?= runs/default

.PHONY: run test test-rust test-python validate bench versus clean

$(VENV)/.deps: requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --only-binary :all: -r requirements.lock
	touch $@

$(STAMP): $(VENV)/.deps $(SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH $(VENV)/bin/maturin develop --release --quiet --locked
	touch $@

run: $(STAMP)
	$(VENV)/bin/powderdamp run scenarios/quick.toml --out $(RUN_DIR) --replace

test: test-rust test-python

# The Rust sources formatted as rustfmt.toml says (`cargo fmt --all` formats them), then the tests.
test-rust:
	cargo fmt --all --check
	cargo test --release --locked -p powderdamp-engine
	cargo test --release --locked -p powderdamp-bench --lib

# The Python tests on two workers (pytest-xdist): most of them wait on subprocesses and files.
test-python: $(STAMP)
	$(PY) -m pytest -q -n 2

validate: $(STAMP)
	cargo test --release --locked -p powderdamp-engine -- --include-ignored
	$(PY) -m pytest -q -m validate

# Speed (docs/performance.md): the reference shear cell, the three models, 1 and 2 threads, then the
# Criterion benchmarks of the contact kernels.
bench: $(STAMP)
	for m in one-gamma default pinned; do for t in 1 2; do $(VENV)/bin/powderdamp bench --model $$m --threads $$t; done; done
	cargo bench --locked -p powderdamp-bench

# The reference case in LAMMPS and in powderdamp, in turns (bench/versus_lammps.py): LAMMPS goes
# into .venv-lammps from bench/lammps.lock; VERSUS_ARGS passes options (e.g. --model default).
LAMMPS_VENV := .venv-lammps
VERSUS_ARGS ?=
$(LAMMPS_VENV)/.installed: bench/lammps.lock
	$(PYTHON) -m venv $(LAMMPS_VENV)
	$(LAMMPS_VENV)/bin/python -m pip install --quiet --only-binary :all: --require-hashes -r bench/lammps.lock
	touch $@

versus: $(STAMP) $(LAMMPS_VENV)/.installed
	$(PY) bench/versus_lammps.py --lmp $(LAMMPS_VENV)/bin/lmp $(VERSUS_ARGS)

clean:
	rm -rf $(VENV) $(LAMMPS_VENV) target runs
