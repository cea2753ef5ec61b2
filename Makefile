# The two commands of the README. Both install the build prerequisites first (cmake and
# libclang for HiGHS) when they are missing, and use the release profile only, so HiGHS
# and rapier are compiled once for runs and tests alike.

WORLD ?= worlds/narrow.toml
ARGS ?=

.PHONY: run test prerequisites

prerequisites:
	@./scripts/prerequisites.sh

## make run [WORLD=worlds/standard.toml] [ARGS="--runs 25"]: one full-body episode on a bundled world
run: prerequisites
	cargo run --release --bin sim -- $(WORLD) $(ARGS)

## make test: build everything and run every test (unit, end-to-end and the Python API's)
test: prerequisites
	cargo build --release --workspace --all-targets
	cargo test --release --workspace
	./scripts/python-tests.sh
