# The two commands of the README: `make demo` runs the main job, `make test` the whole suite.
# Both install the system packages HiGHS needs first (scripts/ensure-deps.sh).

CARGO ?= cargo

.PHONY: demo test deps lint bench

deps:
	@./scripts/ensure-deps.sh

# The warm-water closed loop of the paper, Koopman MPC beside the linearized baseline:
# summary on stdout, traces, summary.json and Figs. 2-5 (SVG and PNG) in out/warm_water/.
demo: deps
	$(CARGO) run --release -- mpc specs/warm_water.stl --compare-linear --out out/warm_water

test: deps
	$(CARGO) test --all-targets
	$(CARGO) test --doc

lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

bench: deps
	$(CARGO) bench
