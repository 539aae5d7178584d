#!/usr/bin/env bash
# Builds the package a user installs: target/debian/retake_<version>_amd64.deb (dpkg-deb over a
# staged tree; no root needed).
#
#   installer/make-deb.sh            (make deb; after `make setup`)
#
# Layout (what engine::data_dir reads when the binary is PREFIX/bin/retake):
#   /usr/bin/retake                                   the release binary, stripped
#   /usr/lib/retake/onnxruntime/libonnxruntime.so.1.32.0   (the onnxruntime==1.32.0 wheel's)
#   /usr/share/retake/data-layout                     marks the installed layout (the version)
#   /usr/share/retake/face/                           the two face ONNX models
#   /usr/share/retake/pocketsphinx/en-us/             PocketSphinx 5.1.1's en-us model
#   /usr/share/retake/whisper/base/                   Whisper base (CTranslate2 checkpoint)
#   /usr/share/retake/model_training/, installer/train_venv.sh   sources for `retake train --setup`
#   /usr/share/applications, mime/packages, icons/hicolor, man/man1, doc/retake
# Depends: computed by dpkg-shlibdeps from the binary and the runtime library, plus what is
# loaded at run time without being linked (Vulkan loader and drivers, X11/Wayland, espeak-ng).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
log() { printf 'make-deb: %s\n' "$*" >&2; }

# Build tools of the package itself (Debian packages; dpkg-dev has dpkg-shlibdeps).
need=()
for p in dpkg-dev librsvg2-bin binutils; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if ((${#need[@]})); then
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  log "installing ${need[*]}"
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

cargo build --release
bin="$here/target/release/retake"
version="$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)"
arch="$(dpkg --print-architecture)"

# Where this checkout's data is, as the binary itself resolves it (and checks it is all there).
data="$(RETAKE_DATA_DIR= "$bin" data)" || { log "data missing; run \`make setup\` first"; exit 1; }
field() { printf '%s\n' "$data" | sed -n "s/^$1: //p"; }
face="$(field 'face models')"
ort="$(field 'onnx runtime')"
sphinx="$(field 'pocketsphinx')"
whisper="$(field 'whisper')"

out="$here/target/debian"
stage="$out/stage"
rm -rf "$stage"
mkdir -p "$stage/DEBIAN" "$stage/usr/bin" "$stage/usr/lib/retake/onnxruntime" \
  "$stage/usr/share/retake/face" "$stage/usr/share/retake/pocketsphinx" \
  "$stage/usr/share/retake/whisper" "$stage/usr/share/retake/installer" \
  "$stage/usr/share/applications" "$stage/usr/share/mime/packages" \
  "$stage/usr/share/man/man1" "$stage/usr/share/doc/retake"

install -m 0755 "$bin" "$stage/usr/bin/retake"
strip --strip-unneeded --remove-section=.comment --remove-section=.note "$stage/usr/bin/retake"
install -m 0644 "$ort" "$stage/usr/lib/retake/onnxruntime/"
strip --strip-unneeded --remove-section=.comment "$stage/usr/lib/retake/onnxruntime/$(basename "$ort")"
install -m 0644 "$face"/*.onnx "$stage/usr/share/retake/face/"
cp -r "$sphinx/en-us" "$stage/usr/share/retake/pocketsphinx/"
rm -f "$stage/usr/share/retake/pocketsphinx/en-us/en-us-phone.lm.bin" # not used
mkdir -p "$stage/usr/share/retake/whisper/base"
install -m 0644 "$whisper/base/"{model.bin,config.json,vocabulary.txt,tokenizer.json} \
  "$stage/usr/share/retake/whisper/base/"
mkdir -p "$stage/usr/share/retake/model_training"
cp -r model_training/src model_training/requirements.txt model_training/CONTRACT.md \
  model_training/README.md "$stage/usr/share/retake/model_training/"
find "$stage/usr/share/retake/model_training" -name '__pycache__' -prune -exec rm -rf {} +
install -m 0755 installer/train_venv.sh "$stage/usr/share/retake/installer/"
printf '%s\n' "$version" > "$stage/usr/share/retake/data-layout"

install -m 0644 installer/deb/retake.desktop "$stage/usr/share/applications/"
install -m 0644 installer/deb/retake-mime.xml "$stage/usr/share/mime/packages/retake.xml"
install -D -m 0644 installer/deb/retake.svg "$stage/usr/share/icons/hicolor/scalable/apps/retake.svg"
for size in 16 24 32 48 64 128 256; do
  dir="$stage/usr/share/icons/hicolor/${size}x${size}/apps"
  mkdir -p "$dir"
  rsvg-convert -w "$size" -h "$size" installer/deb/retake.svg -o "$dir/retake.png"
done

man_tmp="$(mktemp -d)"
trap 'rm -rf "$man_tmp"' EXIT
"$bin" man-pages --out "$man_tmp"
for page in "$man_tmp"/*.1; do
  gzip -9n < "$page" > "$stage/usr/share/man/man1/$(basename "$page").gz"
done

install -m 0644 installer/deb/copyright "$stage/usr/share/doc/retake/copyright"
install -D -m 0644 installer/deb/lintian-overrides "$stage/usr/share/lintian/overrides/retake"
{
  printf 'retake (%s) unstable; urgency=medium\n\n' "$version"
  printf '  * Package of retake %s, built from git %s.\n\n' "$version" \
    "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
  printf ' -- retake developers <retake@users.noreply.github.com>  %s\n' \
    "$(date -R -d "@$(git log -1 --format=%ct 2>/dev/null || date +%s)")"
} | gzip -9n > "$stage/usr/share/doc/retake/changelog.gz"

# Directories 0755, files 0644 unless executable (dpkg-deb keeps the modes).
find "$stage" -type d -exec chmod 0755 {} +
find "$stage/usr/share" -type f -exec chmod 0644 {} +
chmod 0755 "$stage/usr/share/retake/installer/train_venv.sh"

# Linked libraries -> Depends (dpkg-shlibdeps needs a debian/control to read).
shlib_work="$(mktemp -d)"
mkdir -p "$shlib_work/debian"
printf 'Source: retake\n\nPackage: retake\nArchitecture: any\n' > "$shlib_work/debian/control"
shlibs="$(cd "$shlib_work" && dpkg-shlibdeps -O -l"$stage/usr/lib/retake/onnxruntime" \
  "$stage/usr/bin/retake" "$stage/usr/lib/retake/onnxruntime/$(basename "$ort")" 2>/dev/null \
  | sed -n 's/^shlibs:Depends=//p')"
rm -rf "$shlib_work"
[ -n "$shlibs" ] || { log "dpkg-shlibdeps found no dependencies"; exit 1; }
# Loaded at run time with dlopen or run as programs, so not seen by dpkg-shlibdeps.
runtime="libvulkan1, mesa-vulkan-drivers | vulkan-icd, libgl1-mesa-dri, libx11-6, libxcursor1, libxi6, libxrandr2, libxkbcommon0, libxkbcommon-x11-0, libwayland-client0, libwayland-cursor0, libegl1, espeak-ng"

installed_kb="$(du -sk --exclude=DEBIAN "$stage" | cut -f1)"
cat > "$stage/DEBIAN/control" <<EOF
Package: retake
Version: $version
Architecture: $arch
Maintainer: retake developers <retake@users.noreply.github.com>
Installed-Size: $installed_kb
Depends: $shlibs, $runtime
Recommends: zenity, python3-venv
Section: video
Priority: optional
Description: text-based editor for talking-head video
 Edit a talking-head video by editing its transcript: deleted and moved
 words are re-timed in the footage without jump cuts, typed words are
 given a synthesized mouth that says them, and every export that carries
 synthesized frames is watermarked as synthetic.
 .
 The package holds the editor and its command line (retake --render),
 the face tracking models, ONNX Runtime, the PocketSphinx aligner model
 and the Whisper base transcription model. Training the optional neural
 renderer needs PyTorch from PyPI: "retake train --setup" makes that
 environment in the user's cache.
EOF
(cd "$stage" && find usr -type f -print0 | sort -z | xargs -0 md5sum) > "$stage/DEBIAN/md5sums"
chmod 0644 "$stage/DEBIAN/control" "$stage/DEBIAN/md5sums"

deb="$out/retake_${version}_${arch}.deb"
dpkg-deb --root-owner-group -Zxz --build "$stage" "$deb" >&2
log "built $deb ($(du -h "$deb" | cut -f1), installed $((installed_kb / 1024)) MiB)"
printf '%s\n' "$deb"
