#!/usr/bin/env bash
# The Python venv of the tests' independent readers, from PyPI (pinned): OpenTimelineIO and
# its FCPXML and CMX3600 adapters (retake's NLE timelines), and c2pa-python (the C2PA
# manifests of exports). Only tests need it.
#
#   installer/nle_venv.sh
#
# Creates ${RETAKE_NLE_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/retake/nle-venv} (outside the
# repo, so CI's clean clones reuse it). Idempotent: a stamp with the pinned versions makes a
# re-run take < 1 s. Prints the venv's python on stdout (last line); messages go to stderr.
set -euo pipefail

venv="${RETAKE_NLE_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/retake/nle-venv}"
venv="${venv%/}"
python="${PYTHON:-python3}"
pins="opentimelineio==0.18.1 otio-fcpx-xml-adapter==1.0.0 otio-cmx3600-adapter==1.0.0 c2pa-python==0.38.1"
stamp="$venv/.retake-nle-stamp"
log() { printf 'nle_venv: %s\n' "$*" >&2; }

if [[ -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$pins" ]]; then
  log "up to date: $venv"
  printf '%s\n' "$venv/bin/python"
  exit 0
fi
if [[ ! -x "$venv/bin/python" ]]; then
  log "creating venv $venv"
  mkdir -p "$(dirname "$venv")"
  "$python" -m venv "$venv"
fi
rm -f "$stamp"
log "installing $pins"
# shellcheck disable=SC2086
"$venv/bin/python" -m pip install --disable-pip-version-check -q $pins >&2
"$venv/bin/python" -c "import opentimelineio as otio; otio.adapters.from_name('fcpx_xml'); otio.adapters.from_name('cmx_3600'); import c2pa; c2pa.sdk_version()" >&2
printf '%s\n' "$pins" >"$stamp"
log "ready: $venv"
printf '%s\n' "$venv/bin/python"
