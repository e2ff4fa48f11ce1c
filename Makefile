# voxray: `make demo` and `make test` are the whole quick start. Each sets up what it needs.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.deps-$(shell cat requirements/runtime.txt requirements/dev.txt | cksum | cut -d' ' -f1)
export VIRTUAL_ENV := $(abspath $(VENV))
export PYO3_PYTHON := $(abspath $(PY))
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test build browser llvm lint rust-test py-test wheel wheel-test fuzz fuzz-smoke campaign bench bench-deps fmt clean

$(STAMP): requirements/runtime.txt requirements/dev.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements/dev.txt
	@rm -f $(VENV)/.deps-* && touch $@

# The release extension, installed into .venv (editable: python/ is imported in place).
build: $(STAMP)
	$(VENV)/bin/maturin develop --release --quiet --features bench

demo: build
	$(VENV)/bin/voxray demo --out demo-out --force

lint: $(STAMP)
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(VENV)/bin/ruff check python tests fuzz
	$(VENV)/bin/ruff format --check python tests fuzz

rust-test:
	cargo test --workspace --quiet

# Debian's Chromium for the viewer's browser tests (Playwright drives it; no browser is downloaded)
browser:
	@test -x /usr/bin/chromium || { apt-get update -q && apt-get install -y -q chromium; } >/dev/null 2>&1 || \
		echo "py-test: install Debian's chromium for the browser tests"

# Debian's libLLVM for Mitsuba 3's LLVM variant (the multiple-scattering comparison; without it
# Mitsuba runs its slower scalar variant)
llvm:
	@test -e /usr/lib/x86_64-linux-gnu/libLLVM-19.so || { apt-get update -q && apt-get install -y -q libllvm19; } \
		>/dev/null 2>&1 || echo "py-test: install Debian's libllvm19 for Mitsuba's LLVM variant"

py-test: build browser llvm
	$(PY) -m pytest -q

# An abi3 wheel of the product (no benchmark probes, no voxray_bench), in target/wheels.
wheel: $(STAMP)
	rm -f target/wheels/voxray-*.whl
	$(VENV)/bin/maturin build --release --quiet --out target/wheels

# That wheel in a fresh venv, no Rust toolchain on PATH: `voxray render` and Python work.
wheel-test: wheel
	PYTHON=$(PYTHON) bash tests/wheel_test.sh

# Fuzzing (fuzz/): each coverage-guided target for FUZZ_SECONDS; what it finds is saved in
# fuzz/findings/ and stops the run. `make test` runs a short, repeatable smoke of every target
# (4,000 inputs each from the generated corpus, libFuzzer's seed fixed).
FUZZ_SECONDS ?= 60
FUZZ_TARGETS := nrrd nhdr metaimage mha nifti numpy npz tiff dicom api
fuzz: build
	@for t in $(FUZZ_TARGETS); do $(PY) -m fuzz.run $$t $(FUZZ_SECONDS) || exit 1; done

fuzz-smoke: build
	@mkdir -p fuzz/findings
	@for t in $(FUZZ_TARGETS); do \
		$(PY) -m fuzz.run $$t 0 --runs 4000 > fuzz/findings/smoke-$$t.log 2>&1 || { tail -40 fuzz/findings/smoke-$$t.log; exit 1; }; \
		echo "fuzz $$t: $$(grep -h '^Done' fuzz/findings/smoke-$$t.log)"; \
	done

# The campaign the hardening work is judged by: mutated files and hostile argument sets, each
# case in a child process under a 4 GiB address-space limit and a 20 s timeout.
campaign: build
	$(PY) -m fuzz.campaign 20000 8000

test: lint rust-test wheel-test fuzz-smoke py-test

# Benchmarks (not tests): VTK and scikit-image are benchmark-only dependencies; VTK renders
# offscreen through Mesa's OSMesa (Debian's libosmesa6).
bench-deps: $(STAMP) llvm
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements/bench.txt
	@ldconfig -p | grep -q libOSMesa || (apt-get install -y -q libosmesa6 >/dev/null 2>&1 || \
		echo "bench: install Debian's libosmesa6 for the VTK comparison")

bench: build bench-deps
	cargo bench -p voxray-core
	$(VENV)/bin/voxray bench --against vtk,mitsuba --light --mesh --json bench-results.json --images bench-figures --force

fmt: $(STAMP)
	cargo fmt --all
	$(VENV)/bin/ruff format python tests fuzz
	$(VENV)/bin/ruff check --fix python tests fuzz

clean:
	rm -rf target $(VENV) demo-out
