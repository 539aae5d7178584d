# retake — the two commands: `make run` (set up, build, start) and `make test` (set up, lint, test).
# Both do all set-up on a fresh Debian 12 machine first (installer/setup.sh) and are fast when
# it is already done.

SHELL := /bin/bash
export RETAKE_MEDIA ?= $(abspath ../shared/media)
CARGO ?= cargo

.PHONY: setup build run test lint unit bench fmt clean

setup:
	@bash installer/setup.sh

build: setup
	$(CARGO) build --release

# The editor window arrives with the GUI issue (#9). Until then `make run` prints the usage,
# and with VIDEO=path also the facts of that video: `make run VIDEO=clip.mp4`.
run: build
	@./target/release/retake --help
	@if [ -n "$(VIDEO)" ]; then ./target/release/retake info "$(VIDEO)"; fi

lint: setup
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings

unit: setup
	$(CARGO) test

test: lint unit

# Benchmarks (speed targets are reported, not asserted by timed unit tests).
bench: setup
	$(CARGO) test --release --test alignment -- --ignored --nocapture

fmt:
	$(CARGO) fmt

clean:
	$(CARGO) clean
