#!/usr/bin/env bash
# Face-tracking models and runtime for retake (engine::face), all from PyPI, all pinned.
#
#   installer/face_models.sh [VENV_ROOT]        (VENV_ROOT defaults to <repo>/.venv)
#
# Makes, next to VENV_ROOT (so both stay inside the repo's ignored paths):
#   VENV_ROOT-mediapipe/   mediapipe 0.10.21 (the last wheel that ships the face models) with
#                          numpy<2; also runs model_training/tools/mediapipe_reference.py
#   VENV_ROOT-tf2onnx/     tf2onnx + tensorflow-cpu, only to convert the two .tflite models
#   <root>/models/face/face_detection_short_range.onnx, face_landmark.onnx   (converted here,
#                          never committed; the installer bundles them)
#   <root>/models/onnxruntime/onnxruntime/capi/libonnxruntime.so.1.32.0      (loaded by ort)
# where <root> is the folder holding VENV_ROOT. Idempotent: every step leaves a stamp with
# what it installed and is skipped when the stamp matches, so a second run takes < 1 s.
# Prints where the models and the runtime are at the end (engine::data_dir finds them there in
# a checkout; the package ships them under /usr/share/retake and /usr/lib/retake).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv_root="${1:-$here/.venv}"
venv_root="${venv_root%/}"
root="$(cd "$(dirname "$venv_root")" && pwd)"
mp_venv="$venv_root-mediapipe"
tf_venv="$venv_root-tf2onnx"
models="$root/models/face"
ort_dir="$root/models/onnxruntime"
python="${PYTHON:-python3}"
log() { printf 'face_models: %s\n' "$*" >&2; }

mediapipe_version=0.10.21
onnxruntime_version=1.32.0

# Full pins (pip freeze of a working install on Debian 12 / CPython 3.11); the top-level
# packages are named on the pip command line, these fix everything they pull in.
mp_constraints='absl-py==2.5.1
attrs==26.1.0
cffi==2.1.1
contourpy==1.3.3
cycler==0.12.1
flatbuffers==26.12.11
fonttools==4.69.1
jax==0.7.1
jaxlib==0.7.1
kiwisolver==1.5.1
matplotlib==3.11.2
mediapipe==0.10.21
ml_dtypes==0.5.4
numpy==1.26.4
opencv-contrib-python==4.11.0.86
opt_einsum==3.4.0
packaging==26.4
pillow==13.0.0
protobuf==4.25.9
pycparser==3.12
pyparsing==3.3.3
python-dateutil==4.0.0
scipy==1.17.1
sentencepiece==0.2.3
six==1.17.0
sounddevice==0.5.6
tzdata==2026.6'

tf_constraints='absl-py==2.5.1
astunparse==1.6.3
certifi==2026.10.19.post1
charset-normalizer==3.5.3
flatbuffers==26.12.11
gast==0.7.0
google-pasta==0.2.0
grpcio==1.86.0
h5py==3.16.0
idna==3.22
keras==3.16.0
libclang==18.1.1
Markdown==3.11.4
markdown-it-py==4.3.0
MarkupSafe==3.0.4
mdurl==0.1.2
ml_dtypes==0.7.0
namex==0.1.0
numpy==2.1.3
onnx==1.22.0
opt_einsum==3.4.0
optree==0.20.0
packaging==26.4
protobuf==5.29.6
Pygments==2.21.0
requests==2.34.2
rich==15.0.0
six==1.17.0
tensorboard==2.19.0
tensorboard-data-server==0.7.2
tensorflow-io-gcs-filesystem==0.37.1
tensorflow-cpu==2.19.1
termcolor==3.4.0
tf2onnx==1.17.0
typing_extensions==4.16.0
urllib3==2.8.0
Werkzeug==3.1.9
wrapt==2.5.2'

# make_venv DIR STAMP_TEXT PACKAGE...: a venv with exactly these pins, skipped when done.
make_venv() {
  local dir="$1" pins="$2"
  shift 2
  if [ -f "$dir/.retake-pins" ] && [ "$(cat "$dir/.retake-pins")" = "$pins" ]; then
    return 0
  fi
  log "creating $dir"
  rm -rf "$dir"
  "$python" -m venv "$dir"
  local constraints="$dir/.retake-constraints.txt"
  printf '%s\n' "$pins" >"$constraints"
  "$dir/bin/pip" install -q --disable-pip-version-check -c "$constraints" "$@"
  printf '%s' "$pins" >"$dir/.retake-pins"
}

make_venv "$mp_venv" "$mp_constraints" "mediapipe==$mediapipe_version" "numpy<2"

mp_modules="$("$mp_venv/bin/python" -c 'import mediapipe, os; print(os.path.join(mediapipe.__path__[0], "modules"))')"
detector_tflite="$mp_modules/face_detection/face_detection_short_range.tflite"
landmark_tflite="$mp_modules/face_landmark/face_landmark.tflite"
for f in "$detector_tflite" "$landmark_tflite"; do
  [ -f "$f" ] || { log "error: $f is missing from mediapipe $mediapipe_version"; exit 1; }
done

# Convert each model once; the stamp holds the source's hash and the converter's pins.
mkdir -p "$models"
tf_stamp_pins="$(printf '%s' "$tf_constraints" | sha256sum | cut -c1-16)"
convert() {
  local tflite="$1" name="$2"
  local out="$models/$name.onnx" stamp="$models/$name.onnx.stamp"
  local want
  want="$(sha256sum "$tflite" | cut -d' ' -f1) tf2onnx-opset17 $tf_stamp_pins"
  if [ -f "$out" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  make_venv "$tf_venv" "$tf_constraints" tf2onnx==1.17.0 tensorflow-cpu==2.19.1
  log "converting $name.tflite to ONNX"
  local tmp="$models/.$name.onnx.tmp"
  "$tf_venv/bin/python" -m tf2onnx.convert --tflite "$tflite" --output "$tmp" --opset 17 \
    >"$models/.$name.convert.log" 2>&1 || {
    log "error: tf2onnx failed on $tflite (log: $models/.$name.convert.log)"
    exit 1
  }
  mv -f "$tmp" "$out"
  printf '%s' "$want" >"$stamp"
}
convert "$detector_tflite" face_detection_short_range
convert "$landmark_tflite" face_landmark

# ONNX Runtime's shared library, from its wheel (no dependencies needed: only the .so is used).
ort_lib="$ort_dir/onnxruntime/capi/libonnxruntime.so.$onnxruntime_version"
if [ ! -f "$ort_lib" ]; then
  log "fetching onnxruntime $onnxruntime_version"
  rm -rf "$ort_dir"
  "$mp_venv/bin/pip" install -q --disable-pip-version-check --no-deps --target "$ort_dir" \
    "onnxruntime==$onnxruntime_version"
  [ -f "$ort_lib" ] || { log "error: $ort_lib not in the onnxruntime wheel"; exit 1; }
fi

printf 'face models: %s\nonnx runtime: %s\nRETAKE_MEDIAPIPE_PYTHON=%s\n' \
  "$models" "$ort_lib" "$mp_venv/bin/python"
