#!/usr/bin/env bash
# The package as a user gets it (make test-deb; needs root for debootstrap, chroot and mounts,
# and says SKIPPED loudly without it):
#   1. make-deb.sh builds the .deb; lintian must report no errors; the .desktop file validates.
#   2. The binary unpacked with `dpkg-deb -x`, with this checkout's models/ and .venv/ hidden
#      (empty tmpfs mounted over them in a private mount namespace), annotates and renders:
#      it reads only the installed layout.
#   3. A minimal Debian 12 root (debootstrap --variant=minbase) installs the .deb with
#      `apt-get install ./retake_….deb`, so Depends resolve; inside it, with no source tree
#      visible: retake --version, retake data, info, annotate and --render of a one-word
#      insertion on clip-e and clip-c, verify; `gio mime video/mp4` lists retake, and
#      `gio open` on a project's open.retake-project starts retake on that project (retake
#      replaced by a probe that records its arguments, for this one check).
# Cleans up after itself. The debootstrap download cache is ~/.cache/retake/debootstrap.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
media="${RETAKE_MEDIA:-$(cd .. && pwd)/shared/media}"
log() { printf 'test-deb: %s\n' "$*" >&2; }
fail() { log "FAILED: $*"; exit 1; }
t0=$(date +%s)
elapsed() { echo "$(( $(date +%s) - t0 )) s"; }

if [ "$(id -u)" -ne 0 ]; then
  log "SKIPPED: needs root (debootstrap, chroot, mount); run \`sudo make test-deb\`"
  exit 0
fi
for f in clip-e.mpg clip-c.mp4; do
  [ -f "$media/$f" ] || fail "$media/$f missing (set RETAKE_MEDIA to the clips' folder)"
done

need=()
for p in debootstrap lintian desktop-file-utils; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if ((${#need[@]})); then
  log "installing ${need[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

deb="$(bash installer/make-deb.sh | tail -n 1)"
[ -f "$deb" ] || fail "make-deb.sh did not make a package"
log "package: $deb, $(du -h "$deb" | cut -f1); installed size $(dpkg-deb -f "$deb" Installed-Size) KiB"

# 1. lintian and the desktop entry.
lint="$(lintian --tag-display-limit 0 --show-overrides "$deb" 2>&1 || true)"
printf '%s\n' "$lint" | sed 's/^/lintian: /' >&2
if printf '%s\n' "$lint" | grep -q '^E: '; then fail "lintian reports errors"; fi
desktop-file-validate installer/deb/retake.desktop || fail "retake.desktop does not validate"

work="$(mktemp -d /tmp/retake-test-deb.XXXXXX)"
root="$work/root"
cleanup() {
  for m in "$root/proc" "$root/dev/pts" "$root/dev"; do
    mountpoint -q "$m" 2>/dev/null && umount -l "$m"
  done
  rm -rf "$work"
}
trap cleanup EXIT

# The clips and their edits.
mkdir -p "$work/t"
cp "$media/clip-e.mpg" "$media/clip-c.mp4" "$work/t/"
echo "set white with p two soon" > "$work/t/e.txt"
echo "set white with p two very soon" > "$work/t/e-edited.txt"
cat "$media/clip-c.transcript.auto.txt" > "$work/t/c.txt"
sed 's/tonight I want/tonight I really want/' "$work/t/c.txt" > "$work/t/c-edited.txt"
cmp -s "$work/t/c.txt" "$work/t/c-edited.txt" && fail "the clip-c edit did not apply"
cat > "$work/t/run.sh" <<'EOF'
#!/bin/sh
# Annotate, render a one-word insertion and verify, for clip-e and clip-c; $1 is retake.
set -eu
retake="$1"; dir="$2"
cd "$dir"
"$retake" --version
"$retake" data
"$retake" data | grep -q "$3" || { echo "data not resolved from $3"; exit 1; }
for c in e c; do
  video=$(ls clip-$c.*)
  "$retake" info "$video"
  "$retake" annotate "$video" --transcript "$c.txt" -o "$c.retake"
  "$retake" --render --project "$c.retake" --transcript "$c-edited.txt" --out "$c-out.mp4" \
    --consent "packaging test: the speaker's own clip, edited for a test"
  "$retake" verify "$c-out.mp4" --json > "$c-verify.json"
  grep -q '"watermarked": true' "$c-verify.json" || { echo "$c-out.mp4 not watermarked"; exit 1; }
  rm -rf "$c.retake" "$c-out.mp4" "$c-out.provenance.json"
done
echo "run.sh: ok"
EOF
chmod +x "$work/t/run.sh"

# 2. The unpacked binary with the checkout's data hidden.
dpkg-deb -x "$deb" "$work/x"
log "unpacked binary, checkout models/ and .venv/ hidden"
unshare --mount --propagation private sh -c '
  set -e
  for d in models .venv .venv-mediapipe .venv-tf2onnx; do
    [ -d "$1/$d" ] && mount -t tmpfs none "$1/$d"
  done
  [ -z "$(ls -A "$1/models")" ] || { echo "models/ still visible"; exit 1; }
  env -u RETAKE_DATA_DIR "$2/t/run.sh" "$2/x/usr/bin/retake" "$2/t" "installed under $2/x/usr"
' sh "$here" "$work" || fail "the unpacked binary did not annotate and render"
log "unpacked binary: ok ($(elapsed))"

# 3. A clean Debian 12 root.
cache="${XDG_CACHE_HOME:-$HOME/.cache}/retake/debootstrap"
mkdir -p "$cache"
log "debootstrap bookworm (minbase) into $root"
debootstrap --variant=minbase --cache-dir="$cache" bookworm "$root" http://deb.debian.org/debian \
  > "$work/debootstrap.log" 2>&1 || { tail -n 20 "$work/debootstrap.log" >&2; fail "debootstrap"; }
log "root made ($(elapsed))"
cp /etc/resolv.conf "$root/etc/resolv.conf"
mount -t proc proc "$root/proc"
mount --bind /dev "$root/dev"
cp -r "$work/t" "$root/t"
cp "$deb" "$root/t/"
in_root() { chroot "$root" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 "$@"; }
in_root apt-get update -qq
in_root sh -c "DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  /t/$(basename "$deb") libglib2.0-bin shared-mime-info desktop-file-utils" > "$work/apt.log" 2>&1 \
  || { tail -n 30 "$work/apt.log" >&2; fail "apt-get install ./$(basename "$deb")"; }
log "installed in the root ($(elapsed)); $(in_root du -sh /usr/share/retake /usr/lib/retake | tr '\n' ' ')"
[ ! -e "$root$here" ] || fail "the source tree is visible in the root"
in_root /t/run.sh /usr/bin/retake /t "installed under /usr" || fail "retake in the clean root"

# gio: retake offered for video/mp4; a project's marker opens retake on the project.
mime="$(in_root gio mime video/mp4)"
printf '%s\n' "$mime" >&2
printf '%s\n' "$mime" | grep -q retake.desktop || fail "gio mime video/mp4 does not list retake"
in_root /usr/bin/retake annotate /t/clip-e.mpg --transcript /t/e.txt -o /t/p.retake >/dev/null 2>&1
[ -f "$root/t/p.retake/open.retake-project" ] || fail "the project has no open.retake-project"
in_root gio info /t/p.retake/open.retake-project | grep -i "content-type" >&2 || true
mv "$root/usr/bin/retake" "$root/usr/bin/retake.real"
printf '#!/bin/sh\nprintf "%%s\\n" "$@" > /t/probe-args\n' > "$root/usr/bin/retake"
chmod +x "$root/usr/bin/retake"
in_root gio open /t/p.retake/open.retake-project
for _ in $(seq 50); do [ -s "$root/t/probe-args" ] && break; sleep 0.1; done
mv "$root/usr/bin/retake.real" "$root/usr/bin/retake"
log "gio open ran: retake $(tr '\n' ' ' < "$root/t/probe-args" 2>/dev/null)"
grep -qx "open" "$root/t/probe-args" && grep -qx "/t/p.retake/open.retake-project" "$root/t/probe-args" \
  || fail "gio open did not start retake on the project"
in_root /usr/bin/retake data >/dev/null

# Removing the package leaves user data alone.
mkdir -p "$root/root/.local/share/retake" && echo keep > "$root/root/.local/share/retake/keys.toml"
in_root apt-get remove -y -qq retake > "$work/remove.log" 2>&1 || fail "apt-get remove retake"
[ -f "$root/root/.local/share/retake/keys.toml" ] && [ -d "$root/t/p.retake" ] \
  || fail "removing the package touched user data"
log "PASSED in $(elapsed)"
