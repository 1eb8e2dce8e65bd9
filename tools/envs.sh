#!/usr/bin/env bash
# Create the project's virtual environments (idempotent; a stamp file makes re-runs instant).
#
#   bash tools/envs.sh                 # all of them: core core-np2 bpy-4.2 bpy-4.5 bpy-5.0 bpy-5.1 bpy-5.2 bpy-5.3
#   bash tools/envs.sh core bpy-4.5    # only these
#   bash tools/envs.sh --python bpy-5.3   # the interpreter that environment is made from (exit 1: none here)
#   bash tools/envs.sh --python-version bpy-5.3   # the Python version it needs: 3.13
#
# Blender 4.2-5.0 are Python 3.11 builds, 5.1-5.3 Python 3.13 builds (their bpy wheels exist for that
# Python only).  The interpreters: PYTHON311 (or PYTHON) / PYTHON313 if set, else python3.11 /
# python3.13 on the PATH if it runs (a pyenv shim for an unselected version refuses: it doesn't count),
# else the newest $(pyenv root)/versions/3.11.* / 3.13.*.  core-np2 runs the pure tests on a numpy 2
# and newer scipy on Python 3.11 (so even without a 3.13 the pure part meets numpy 2).
# Environments live in .venvs/ (override with INGRESS_VENVS=DIR).  Each bpy wheel is about 1 GB
# installed; pip's cache makes a second install fast.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENVS="${INGRESS_VENVS:-$ROOT/.venvs}"

COMMON="numpy==1.26.4 scipy==1.13.1 pytest==8.3.5"
# What pip resolves for bpy 5.1.2-5.3.1 on Python 3.13 (bpy needs numpy>=2.2,<3), pinned.
COMMON313="numpy==2.5.5 scipy==1.18.1 pytest==8.3.5"
declare -A REQS=(
  [core]="$COMMON ruff==0.8.6 distributed==2026.11.0"
  [core-np2]="numpy==2.4.6 scipy==1.17.1 pytest==8.3.5 distributed==2026.11.0"
  [bpy-4.2]="bpy==4.2.23 $COMMON"
  [bpy-4.5]="bpy==4.5.17 $COMMON"
  [bpy-5.0]="bpy==5.0.1 $COMMON"
  [bpy-5.1]="bpy==5.1.2 $COMMON313"
  [bpy-5.2]="bpy==5.2.6 $COMMON313"
  [bpy-5.3]="bpy==5.3.1 $COMMON313"
)
declare -A PYVER=([bpy-5.1]=3.13 [bpy-5.2]=3.13 [bpy-5.3]=3.13)  # everything else: 3.11
ALL=(core core-np2 bpy-4.2 bpy-4.5 bpy-5.0 bpy-5.1 bpy-5.2 bpy-5.3)

# is_python PATH VERSION: PATH runs and is that Python version.
is_python() {
  [ -n "$1" ] && "$1" -c "import sys; sys.exit(0 if '%d.%d' % sys.version_info[:2] == '$2' else 1)" \
    >/dev/null 2>&1
}

# find_python VERSION: print the interpreter of that version to use (see the header); an explicitly
# set PYTHON311 / PYTHON / PYTHON313 that is not that version is an error, not a reason to look further.
find_python() {
  local ver="$1" var candidate root
  for var in "PYTHON${ver/./}" $([ "$ver" = 3.11 ] && echo PYTHON); do
    candidate="${!var:-}"
    [ -n "$candidate" ] || continue
    if is_python "$candidate" "$ver"; then echo "$candidate"; return 0; fi
    echo "envs: $var=$candidate is not a working Python $ver" >&2
    return 1
  done
  local -a candidates=("$(command -v "python$ver" 2>/dev/null || true)")
  if command -v pyenv >/dev/null 2>&1 && root="$(pyenv root 2>/dev/null)"; then
    # newest patch release first
    while IFS= read -r candidate; do candidates+=("$candidate"); done \
      < <(ls -d "$root/versions/$ver".*/bin/python"$ver" 2>/dev/null | sort -rV)
  fi
  for candidate in "${candidates[@]}"; do
    if is_python "$candidate" "$ver"; then echo "$candidate"; return 0; fi
  done
  return 1
}

python_version_of() { echo "${PYVER[$1]:-3.11}"; }

case "${1:-}" in
  --python|--python-version)
    [ -n "${REQS[${2:-}]:-}" ] || { echo "envs: unknown environment '${2:-}' (known: ${ALL[*]})" >&2; exit 2; }
    if [ "$1" = --python-version ]; then python_version_of "$2"; exit 0; fi
    find_python "$(python_version_of "$2")"
    exit $? ;;
esac

names=("$@")
[ ${#names[@]} -eq 0 ] && names=("${ALL[@]}")
mkdir -p "$VENVS"

for name in "${names[@]}"; do
  reqs="${REQS[$name]:-}"
  if [ -z "$reqs" ]; then
    echo "envs: unknown environment '$name' (known: ${ALL[*]})" >&2
    exit 2
  fi
  ver="$(python_version_of "$name")"
  if ! PY="$(find_python "$ver")"; then
    echo "envs: no Python $ver found for $name (set PYTHON${ver/./}=/path/to/python$ver)" >&2
    exit 2
  fi
  dir="$VENVS/$name"
  stamp="$dir/.ingress-stamp"
  (
    # One writer per environment, even when several scripts run at once in this checkout.
    exec 9>"$VENVS/.$name.lock"
    flock 9
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$reqs" ] && [ -x "$dir/bin/python" ] \
        && is_python "$dir/bin/python" "$ver"; then
      echo "envs: $name up to date"
      exit 0
    fi
    start=$(date +%s)
    echo "envs: creating $name (Python $ver, $reqs)"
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
