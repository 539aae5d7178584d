#!/usr/bin/env bash
# The Python venv that trains retake's neural face renderer (model_training/, retake_train).
#
#   installer/train_venv.sh
#
# Creates ${RETAKE_TRAIN_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/retake/train-venv} -- outside the
# repo, so CI's clean clones reuse it (torch from PyPI pulls ~2.5 GB of CUDA libraries; the venv
# is ~5.4 GB) -- installs model_training/requirements.txt (fully pinned) and puts
# model_training/src on the venv's path (a .pth file) so `python -m retake_train` works from
# anywhere. Idempotent: a stamp (a copy of requirements.txt plus the source path) makes a re-run
# take < 1 s. Prints the venv's python on stdout (last line); messages go to stderr.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${RETAKE_TRAIN_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/retake/train-venv}"
venv="${venv%/}"
python="${PYTHON:-python3}"
reqs="$here/model_training/requirements.txt"
src="$here/model_training/src"
stamp="$venv/.retake-train-stamp"
log() { printf 'train_venv: %s\n' "$*" >&2; }

[[ -f "$reqs" ]] || { log "missing $reqs"; exit 1; }
want="$(cat "$reqs"; printf 'src=%s\n' "$src")"

if [[ -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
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
log "installing $reqs (torch pulls CUDA libraries: several GB, minutes)"
"$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$reqs" >&2

# The package itself: a .pth file (what `pip install -e` amounts to, without a build backend).
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
printf '%s\n' "$src" > "$site/retake_train.pth"
"$venv/bin/python" -c 'import retake_train, torch, onnx, onnxruntime' >&2 \
  || { log "import check failed in $venv"; exit 1; }

printf '%s\n' "$want" > "$stamp"
log "ready: $venv"
printf '%s\n' "$venv/bin/python"
