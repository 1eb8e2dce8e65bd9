#!/usr/bin/env bash
# THE test command (README, CI):  bash tools/test.sh [extra pytest arguments]
#
# 1. sets up the environments (tools/envs.sh: core + bpy 4.2 / 4.5 / 5.0, numpy 1.26.4);
# 2. ruff check;
# 3. the pure tests (tests/core) once, in .venvs/core (no Blender);
# 4. builds and validates the extension zips (tools/build.py);
# 5. the Blender tests (tests/blender) under each bpy version.
# Every stage runs even when an earlier test stage failed; the exit status is non-zero if any stage
# failed, ran no test (pytest exit 5) or timed out.  Knobs: INGRESS_BLENDERS="4.5" (versions to test),
# INGRESS_STAGE_TIMEOUT=seconds (default 1800 per stage), INGRESS_VENVS=dir.
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENVS="${INGRESS_VENVS:-$ROOT/.venvs}"
read -r -a BLENDERS <<< "${INGRESS_BLENDERS:-4.2 4.5 5.0}"
STAGE_TIMEOUT="${INGRESS_STAGE_TIMEOUT:-1800}"
PYTEST_ARGS=("$@")

SUMMARY=()
FAILED=0
T0=$(date +%s)

# run_stage NAME COMMAND...: run with a timeout, record PASS/FAIL and the time taken.
run_stage() {
  local name="$1"; shift
  local start rc verdict
  start=$(date +%s)
  echo
  echo "=== test.sh: $name"
  timeout -k 30 "$STAGE_TIMEOUT" "$@"
  rc=$?
  case $rc in
    0) verdict="PASS" ;;
    5) verdict="FAIL (no tests ran)" ;;
    124|137) verdict="FAIL (timed out after ${STAGE_TIMEOUT} s)" ;;
    *) verdict="FAIL (exit $rc)" ;;
  esac
  [ $rc -eq 0 ] || FAILED=$((FAILED + 1))
  SUMMARY+=("$(printf '%-36s %-30s %5d s' "$name" "$verdict" $(( $(date +%s) - start )))")
  echo "=== test.sh: $name: $verdict"
  return $rc
}

summary() {
  echo
  echo "=== test.sh summary"
  printf '%s\n' "${SUMMARY[@]}"
  if [ "$FAILED" -eq 0 ]; then
    echo "test.sh: all ${#SUMMARY[@]} stages passed in $(( $(date +%s) - T0 )) s"
  else
    echo "test.sh: $FAILED of ${#SUMMARY[@]} stages FAILED ($(( $(date +%s) - T0 )) s)"
  fi
}

envs=(core)
for v in "${BLENDERS[@]}"; do envs+=("bpy-$v"); done
if ! run_stage "environments" bash tools/envs.sh "${envs[@]}"; then
  summary
  exit 1
fi

run_stage "ruff check" "$VENVS/core/bin/ruff" check .

run_stage "pure tests (tests/core)" "$VENVS/core/bin/python" -m pytest tests/core -q -rfE "${PYTEST_ARGS[@]}"

BUILD_PY="$VENVS/bpy-${BLENDERS[-1]}/bin/python"
run_stage "build + validate extension" "$BUILD_PY" tools/build.py

for v in "${BLENDERS[@]}"; do
  run_stage "Blender $v tests (tests/blender)" \
    "$VENVS/bpy-$v/bin/python" -m pytest tests/blender -q -rfE "${PYTEST_ARGS[@]}"
done

summary
[ "$FAILED" -eq 0 ]
