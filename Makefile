# retake — the two commands: `make run` (set up, build, start) and `make test` (set up, lint, test).
# Both do all set-up on a fresh Debian 12 machine first (installer/setup.sh) and are fast when
# it is already done.

SHELL := /bin/bash
export RETAKE_MEDIA ?= $(abspath ../shared/media)
CARGO ?= cargo

.PHONY: setup train-env nle-env build run test lint unit bench bench-long bench-faults deb test-deb fmt clean

setup:
	@bash installer/setup.sh

# The neural renderer's training environment (PyTorch, ~5 GB, outside the repo so clean
# clones reuse it): only for `retake train` and the tests, never needed to run the editor.
TRAIN_PYTHON = $(shell bash installer/train_venv.sh | tail -n 1)
train-env:
	@bash installer/train_venv.sh >/dev/null

# OpenTimelineIO and its FCPXML/EDL adapters, for the timeline-export tests (pinned, PyPI).
nle-env:
	@bash installer/nle_venv.sh >/dev/null

build: setup
	$(CARGO) build --release

# Opens the editor; `make run OPEN=path/to/NAME.retake` (or a video) opens that.
run: build
	./target/release/retake $(if $(OPEN),open "$(OPEN)",)

lint: setup
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

unit: setup train-env nle-env
	$(CARGO) test --workspace
	cd model_training && "$(TRAIN_PYTHON)" -m pytest -q tests

test: lint unit

# Benchmarks (speed targets are reported, not asserted by timed unit tests).
bench: setup
	$(CARGO) test --release --test alignment -- --ignored --nocapture
	$(CARGO) test --release --test face_reference -- --ignored --nocapture
	$(CARGO) test --release --test export -- --ignored --nocapture
	$(CARGO) test --release --test smart_export -- --ignored --nocapture
	$(CARGO) test --release --test transcribe -- --ignored --nocapture
	$(CARGO) test --release --test long_alignment -- --ignored --nocapture
	$(CARGO) test --release --test alignment_stress -- --ignored --nocapture
	$(CARGO) test --release --test typing_latency -- --ignored --nocapture
	$(CARGO) test --release --test preview_on_gpu -- --ignored --nocapture
	$(CARGO) test --release --test intelligibility -- --ignored --nocapture
	$(CARGO) test --release --test watermark_robustness -- --ignored --nocapture --test-threads 2
	$(CARGO) run --release -- bench-search --text "$(abspath ../shared/paper/fried2019-text-based-editing-of-talking-head-video.md)"

# An hour of video (issue 27): clip-f repeated 8x (9.5 min) and 50x (60 min), annotated once
# into ~/.cache/retake/long-video/ (the first run annotates for about half an hour), then
# annotate, open, plan, keystroke -> preview and a one-word export measured, as one table.
bench-long: setup
	$(CARGO) test --release --test long_video -- --ignored --nocapture

# The fault searches at full size (make test runs 120 of the 1200 generated project-file
# corruptions, 3 of the 30 kills per command and 24 of the 200 damaged clips).
bench-faults: setup
	RETAKE_FAULT_CASES=1200 $(CARGO) test --release --test corrupt_files -- --nocapture
	RETAKE_KILLS=30 $(CARGO) test --release --test kill_anywhere -- --nocapture
	RETAKE_MEDIA_CASES=200 $(CARGO) test --release --test corrupt_media -- --nocapture

# The package a user installs: target/debian/retake_<version>_amd64.deb (no root needed).
deb: setup
	@bash installer/make-deb.sh

# The package on a clean Debian 12 root (debootstrap; needs root, minutes; SKIPPED without).
test-deb: setup
	@bash installer/test-deb.sh

fmt:
	$(CARGO) fmt --all

clean:
	$(CARGO) clean
