#!/usr/bin/env bash
# Build the goja harness (farm/flamenco/goja_harness): Flamenco Manager's JavaScript engine, to
# compile the Flamenco job type the way a Manager does.  Idempotent; rebuilds when the source changed.
#
#   bash tools/goja.sh          # build; the harness's path is the last line printed
#   bash tools/goja.sh check    # build, then compile farm/flamenco/ingress-sweep.js with sample settings
#
# Needs Go and goja from Debian (golang-go, golang-github-dop251-goja-dev); installs them with
# apt-get when missing (as root, as CI runs).  Builds offline in GOPATH mode from /usr/share/gocode.
# Output in build/goja/ (override with INGRESS_GOJA_DIR=DIR).
# Another goja, e.g. the revision a Manager builds with (Flamenco 3.3-3.9: 81d76064690d): put its source in
# GOPATH/src/github.com/dop251/goja and set INGRESS_GOJA_GOPATH=GOPATH and a separate INGRESS_GOJA_DIR
# (newer gojas also need golang-github-go-sourcemap-sourcemap-dev and golang-github-google-pprof-dev).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SRC="$ROOT/farm/flamenco/goja_harness"
OUT="${INGRESS_GOJA_DIR:-$ROOT/build/goja}"
GOPATH_DEBIAN=/usr/share/gocode
PKGS=(golang-go golang-github-dop251-goja-dev)

have_tools() { command -v go >/dev/null 2>&1 && [ -d "$GOPATH_DEBIAN/src/github.com/dop251/goja" ]; }

if ! have_tools; then
  if [ "$(id -u)" != 0 ]; then
    echo "goja.sh: Go and goja are missing; install them: apt-get install ${PKGS[*]}" >&2
    exit 2
  fi
  echo "goja.sh: installing ${PKGS[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  if ! apt-get install -y -q "${PKGS[@]}" >&2; then
    apt-get update -q >&2
    apt-get install -y -q "${PKGS[@]}" >&2
  fi
  have_tools || { echo "goja.sh: ${PKGS[*]} installed, but go or goja still missing" >&2; exit 2; }
fi

mkdir -p "$OUT"
BIN="$OUT/goja-harness"
exec 9>"$OUT/.lock"
flock 9
if [ ! -x "$BIN" ] || [ -n "$(find "$SRC" -newer "$BIN" -name '*.go' 2>/dev/null)" ]; then
  echo "goja.sh: building $BIN" >&2
  (cd "$SRC" && GO111MODULE=off GOPATH="${INGRESS_GOJA_GOPATH:+$INGRESS_GOJA_GOPATH:}$GOPATH_DEBIAN" \
     GOCACHE="$OUT/cache" GOFLAGS= \
     go build -o "$BIN.tmp" .)
  mv -f "$BIN.tmp" "$BIN"
fi
flock -u 9

if [ "${1:-}" = check ]; then
  settings="$(mktemp)"
  trap 'rm -f "$settings"' EXIT
  cat > "$settings" <<EOF
{"addon_root": "$ROOT", "out_dir": "/farm/sweep", "grid": "d=0.85:1.0:3 s=-0.03,0.06",
 "strategies": "A_head_first,B_hips_first", "statures": "1.6,1.8", "chunk_size": 5,
 "review_designs": "3", "heatmap": "d,s"}
EOF
  tasks="$("$BIN" "$ROOT/farm/flamenco/ingress-sweep.js" "$settings" | grep -c '"name": "\(plan\|merge\|chunk-\|review-\|clip-\)')" || true
  # plan + 5 chunks + merge + review + clip
  if [ "$tasks" != 9 ]; then
    echo "goja.sh check: expected 9 tasks from farm/flamenco/ingress-sweep.js, got ${tasks:-none}" >&2
    exit 1
  fi
  echo "goja.sh check: farm/flamenco/ingress-sweep.js compiles in goja (strict mode): 9 tasks"
fi
echo "$BIN"
