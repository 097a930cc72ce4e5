# The two commands of the README: `make demo` runs the main job, `make test` the whole suite.
# Both install the system packages HiGHS needs first (scripts/ensure-deps.sh).

CARGO ?= cargo

.PHONY: demo test deps lint bench

deps:
	@./scripts/ensure-deps.sh

demo: deps
	$(CARGO) run --release -- check specs/*.stl

test: deps
	$(CARGO) test --all-targets
	$(CARGO) test --doc

lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

bench: deps
	$(CARGO) bench
