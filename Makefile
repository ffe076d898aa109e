# Every target creates the virtual environment and installs the project by itself.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo reproduce test test-simd validate bench lint format clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,dev]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/beaksense demo --out demo-output --force

reproduce: $(STAMP)
	MPLBACKEND=Agg $(BIN)/beaksense reproduce --out reproduction --force

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -m "not validation"

# The long checks against independent physics (the PyElastica engine against the
# co-rotational beam, the design σ against a Monte Carlo of the estimator) and the estimator
# on the independent validation sets (PyElastica's rod): the targets' tests, then the
# reports (docs/results/validation.md and docs/results/fresh are this output).
validate: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -m validation
	MPLBACKEND=Agg $(BIN)/beaksense validate --out validation-results
	MPLBACKEND=Agg $(BIN)/beaksense validate validation/cosserat-fresh --out validation-results/fresh

# The twin and golden tests again with NumPy's SIMD dispatch limited to its baseline (every
# dispatched feature this CPU has switched off), as on an older CPU: their tolerances must
# come from round-off, not from this machine's last bits.
test-simd: $(STAMP)
	NPY_DISABLE_CPU_FEATURES="$$($(BIN)/python -c "import numpy as np; print(' '.join(np.show_config(mode='dicts')['SIMD Extensions'].get('found', [])))")" \
	MPLBACKEND=Agg $(BIN)/python -W error::ImportWarning -m pytest -q -m "(twin or golden) and not validation"

bench: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python benchmarks/run_benchmarks.py --out benchmarks/results.md

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) demo-output .pytest_cache

.PHONY: fuzz soak control-matrix

# The force loop's long matrices (minutes on 2 cores): the fault matrix on both harnesses,
# the light-setpoint grid (rigid objects and 20–2000 N/m ones), the object-compliance
# accuracy; the suite runs one fixed-seed case of each.
control-matrix: $(STAMP)
	$(BIN)/python benchmarks/fault_matrix.py --out benchmarks/fault-matrix.md
	$(BIN)/python benchmarks/control_grid.py --out benchmarks/control-grid.md
	$(BIN)/python benchmarks/control_grid.py --object-stiffness 20,200,2000 --out benchmarks/control-grid-objects.md
	$(BIN)/python benchmarks/compliance_accuracy.py --out benchmarks/compliance-accuracy.md

fuzz: $(STAMP)
	BEAKSENSE_FUZZ_EXAMPLES=200000 BEAKSENSE_HYPOTHESIS_PROFILE=random MPLBACKEND=Agg \
	$(BIN)/python -m pytest -q -m "fuzz and not validation"

soak: $(STAMP)
	$(BIN)/python benchmarks/soak.py --out benchmarks/soak.md
