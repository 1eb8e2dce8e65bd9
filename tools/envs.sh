#!/usr/bin/env bash
# Create the project's virtual environments (idempotent; a stamp file makes re-runs instant).
#
#   bash tools/envs.sh                 # all of them: core core-np2 bpy-4.2 bpy-4.5 bpy-5.0
#   bash tools/envs.sh core bpy-4.5    # only these
#
# core-np2 runs the pure tests on a current numpy 2 and scipy (what Blender 5.1's Python 3.13
# ships is numpy 2; its bpy wheel is not out, so the pure part is checked on 2.x here).
#
# The only prerequisite is python3.11 (override with PYTHON=/path/to/python3.11).
# Environments live in .venvs/ (override with INGRESS_VENVS=DIR).  Each bpy wheel is about 1 GB
# installed; pip's cache makes a second install fast.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-python3.11}"
VENVS="${INGRESS_VENVS:-$ROOT/.venvs}"

COMMON="numpy==1.26.4 scipy==1.13.1 pytest==8.3.5"
declare -A REQS=(
  [core]="$COMMON ruff==0.8.6 distributed==2026.11.0"
  [core-np2]="numpy==2.4.6 scipy==1.17.1 pytest==8.3.5 distributed==2026.11.0"
  [bpy-4.2]="bpy==4.2.23 $COMMON"
  [bpy-4.5]="bpy==4.5.17 $COMMON"
  [bpy-5.0]="bpy==5.0.1 $COMMON"
)
ALL=(core core-np2 bpy-4.2 bpy-4.5 bpy-5.0)

if ! command -v "$PY" >/dev/null 2>&1; then
  echo "envs: $PY not found; Python 3.11 is required (set PYTHON=/path/to/python3.11)" >&2
  exit 2
fi
if ! "$PY" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)'; then
  echo "envs: $PY is $("$PY" -V 2>&1), but the bpy wheels need Python 3.11" >&2
  exit 2
fi

names=("$@")
[ ${#names[@]} -eq 0 ] && names=("${ALL[@]}")
mkdir -p "$VENVS"

for name in "${names[@]}"; do
  reqs="${REQS[$name]:-}"
  if [ -z "$reqs" ]; then
    echo "envs: unknown environment '$name' (known: ${ALL[*]})" >&2
    exit 2
  fi
  dir="$VENVS/$name"
  stamp="$dir/.ingress-stamp"
  (
    # One writer per environment, even when several scripts run at once in this checkout.
    exec 9>"$VENVS/.$name.lock"
    flock 9
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$reqs" ] && [ -x "$dir/bin/python" ]; then
      echo "envs: $name up to date"
      exit 0
    fi
    start=$(date +%s)
    echo "envs: creating $name ($reqs)"
    rm -rf "$dir"
    "$PY" -m venv "$dir"
    # shellcheck disable=SC2086
    # (pip's notes about this machine's optional local indexes are noise: filtered out)
    "$dir/bin/python" -m pip install --quiet --disable-pip-version-check $reqs \
      2> >(grep -v "is ignored: it is neither a file nor a directory" >&2)
    echo "$reqs" > "$stamp"
    echo "envs: $name ready in $(( $(date +%s) - start )) s"
  )
done
