# The two commands of the README: `make demo` runs the main job, `make test` the whole suite.
# Both first run scripts/ensure-deps.sh: a prebuilt HiGHS into .deps/ (or, failing that, the
# packages to compile it from source). Both build in the release profile, so the dependencies
# are compiled once for the demo and the tests.

CARGO ?= cargo

.PHONY: demo test pytest serve-test deps lint bench install wheel

deps:
	@./scripts/ensure-deps.sh

# The warm-water closed loop of the paper, Koopman MPC beside the linearized baseline:
# summary on stdout, traces, summary.json and Figs. 2-5 (SVG and PNG) in out/warm_water/.
# Then the same loop with output constraints tightened by 0.002 degC per prediction step
# (docs/experiments.md), which keeps every step feasible, in out/warm_water_tightened/.
# Then the paper's cycling with the calibrated plant: the same loop on `--plant calibrated`
# (docs/plant.md), where the heat pump switches off and y stays in 40-45 degC after 420 s, in
# out/warm_water_calibrated/.
demo: deps
	$(CARGO) run --release -- mpc specs/warm_water.stl --compare-linear --out out/warm_water
	$(CARGO) run --release -- mpc specs/warm_water.stl --compare-linear --margin-growth 0.002 --policy stop --out out/warm_water_tightened
	$(CARGO) run --release -- mpc specs/warm_water.stl --compare-linear --plant calibrated --out out/warm_water_calibrated

test: deps
	$(CARGO) test --release --all-targets
	$(CARGO) test --release --doc
	./scripts/python-tests.sh

# The Python package (python/, docs/python.md): a venv in .venv/ on first use, the package
# built into it with maturin, then its pytest suite.
pytest: deps
	./scripts/python-tests.sh

# `stlc serve` end to end (docs/deploy.md): the binary with `--features opcua`, against the
# OPC UA test plant (scripts/serve-plant.py, asyncua in .venv-serve/) on loopback: a clean
# 20-period run compared with `stlc mpc`, a secure one, and the fault cases. Not in `make test`
# (the OPC UA client's build is heavy). `make serve-test CASES=day144` runs the 144-period day.
serve-test: deps
	./scripts/serve-tests.sh $(CASES)

lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings
	PYO3_PYTHON=$${PYO3_PYTHON:-python3} $(CARGO) clippy --release -p stlc-python --all-targets -- -D warnings

bench: deps
	$(CARGO) bench

# Installs `stlc` into PREFIX (default ~/.local): the binary in PREFIX/bin and, when it was
# linked against the prebuilt HiGHS of .deps/, libhighs.so in PREFIX/lib/stlc, where the
# binary's second rpath ($ORIGIN/../lib/stlc) finds it once the clone is gone.
# The installed binary is the release binary, with `stlc serve`'s OPC UA client (feature
# `opcua`, docs/deploy.md); `make demo` and `make test` build without it, for their time.
# `make install PREFIX=$HOME/.cargo` is `cargo install --path . --features opcua` with the
# library beside it.
PREFIX ?= $(HOME)/.local
install: deps
	$(CARGO) build --release --features opcua --bin stlc
	install -D -m 755 target/release/stlc $(PREFIX)/bin/stlc
	if [ -f .deps/highs/lib/libhighs.so ]; then \
	  install -D -m 644 .deps/highs/lib/libhighs.so $(PREFIX)/lib/stlc/libhighs.so; fi

# A self-contained wheel of the Python package in dist/: maturin's auditwheel repair copies
# libhighs.so into the wheel (stlc.libs/) and the extension finds it there, so the wheel
# installs on another machine with the same or a newer glibc. Uses the venv of `make pytest`.
wheel: deps
	./scripts/python-tests.sh --collect-only -q >/dev/null
	.venv/bin/pip install --quiet --disable-pip-version-check patchelf
	cd python && PATH="$(CURDIR)/.venv/bin:$$PATH" ../.venv/bin/maturin build --release --auditwheel repair -o ../dist
