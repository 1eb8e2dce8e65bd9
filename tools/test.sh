#!/usr/bin/env bash
# THE test command (README, CI):  bash tools/test.sh [extra pytest arguments]
#
# 1. sets up the environments (tools/envs.sh: core, core-np2, bpy 4.2 / 4.5 / 5.0 on Python 3.11 and
#    bpy 5.1 / 5.2 / 5.3 on Python 3.13);
# 2. ruff check;
# 3. the pure tests (tests/core) in .venvs/core (numpy 1.26.4, no Blender);
# 4. the pure tests again in .venvs/core-np2 (numpy 2 and a newer scipy, on Python 3.11);
# 5. builds and validates the extension zips (tools/build.py);
# 6. the Blender tests (tests/blender) under each bpy version.
# Where no Python 3.13 is found (PYTHON313, python3.13 on the PATH, pyenv) the 5.1-5.3 stages say so in
# one line and show as NOT RUN in the summary; with INGRESS_REQUIRE_ALL=1 (.ci/run sets it) a stage
# that could not run counts as failed.
# Every stage runs even when an earlier test stage failed; the exit status is non-zero if any stage
# failed, ran no test (pytest exit 5), skipped a test that is not an explicit opt-in, or timed out.
# A test stage prints how many tests it skipped and xfailed and why (any xfail that is not strict, has
# run=False or is an imperative pytest.xfail() fails the stage: it could never turn red); an opt-in
# skip's reason starts with
# "opt-in:" (pytest marker `opt_in("ENV_VAR")`, tests/conftest.py), e.g. INGRESS_FULL_REGEN=1 runs
# the full sample regeneration.  Knobs: INGRESS_BLENDERS="4.5 5.3" (versions to test),
# INGRESS_STAGE_TIMEOUT=seconds (default 1800 per stage), INGRESS_VENVS=dir, INGRESS_NP2=0 (leave out
# the numpy 2 stage).
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENVS="${INGRESS_VENVS:-$ROOT/.venvs}"
read -r -a BLENDERS <<< "${INGRESS_BLENDERS:-4.2 4.5 5.0 5.1 5.2 5.3}"
STAGE_TIMEOUT="${INGRESS_STAGE_TIMEOUT:-1800}"
NP2="${INGRESS_NP2:-1}"
REQUIRE_ALL="${INGRESS_REQUIRE_ALL:-0}"
PYTEST_ARGS=("$@")
LOGDIR="$(mktemp -d)"
trap 'rm -rf "$LOGDIR"' EXIT

SUMMARY=()
FAILED=0
NOT_RUN=0
T0=$(date +%s)

# shellcheck source=tools/skips.sh
source "$ROOT/tools/skips.sh"

# run_stage NAME COMMAND...: run with a timeout, record PASS/FAIL, the skips and the time taken.
run_stage() {
  local name="$1"; shift
  local start rc verdict log
  start=$(date +%s)
  log="$LOGDIR/stage.log"
  echo
  echo "=== test.sh: $name"
  timeout -k 30 "$STAGE_TIMEOUT" "$@" 2>&1 | tee "$log"
  rc=${PIPESTATUS[0]}
  case $rc in
    0) verdict="PASS" ;;
    5) verdict="FAIL (no tests ran)" ;;
    124|137) verdict="FAIL (timed out after ${STAGE_TIMEOUT} s)" ;;
    *) verdict="FAIL (exit $rc)" ;;
  esac
  local skips=""
  if [ "${IS_PYTEST:-0}" = 1 ]; then
    skip_report "$log"
    skips="$SKIPS_TEXT"
    echo "=== test.sh: $name: $SKIPS_TEXT"
    [ ${#SKIP_LINES[@]} -eq 0 ] || printf '%s\n' "${SKIP_LINES[@]}"
    if [ $rc -eq 0 ] && [ "$BAD_SKIPS" -gt 0 ]; then
      verdict="FAIL ($BAD_SKIPS skipped, not opt-in)"
      rc=1
    fi
    if [ $rc -eq 0 ] && [ "$BAD_XFAILS" -gt 0 ]; then
      verdict="FAIL ($BAD_XFAILS loose xfails)"
      rc=1
    fi
  fi
  [ $rc -eq 0 ] || FAILED=$((FAILED + 1))
  SUMMARY+=("$(printf '%-36s %-30s %5d s  %s' "$name" "$verdict" $(( $(date +%s) - start )) "$skips")")
  echo "=== test.sh: $name: $verdict"
  return $rc
}

# pytest_stage NAME PYTHON TESTDIR: a pytest run whose skips are reported and checked.
pytest_stage() {
  local name="$1" py="$2" dir="$3"
  IS_PYTEST=1 run_stage "$name" "$py" -m pytest "$dir" -q -rfEsxX "${PYTEST_ARGS[@]}"
}

# not_run NAME WHY: a stage that cannot run on this machine (a failure with INGRESS_REQUIRE_ALL=1).
not_run() {
  local verdict="NOT RUN ($2)"
  if [ "$REQUIRE_ALL" = 1 ]; then
    verdict="FAIL (not run: $2)"
    FAILED=$((FAILED + 1))
  else
    NOT_RUN=$((NOT_RUN + 1))
  fi
  SUMMARY+=("$(printf '%-36s %-30s %5s' "$1" "$verdict" "-")")
}

summary() {
  echo
  echo "=== test.sh summary"
  printf '%s\n' "${SUMMARY[@]}"
  local ran=$(( ${#SUMMARY[@]} - NOT_RUN )) extra=""
  [ "$NOT_RUN" -eq 0 ] || extra=", $NOT_RUN NOT RUN"
  if [ "$FAILED" -eq 0 ]; then
    echo "test.sh: all $ran stages passed$extra in $(( $(date +%s) - T0 )) s"
  else
    echo "test.sh: $FAILED of ${#SUMMARY[@]} stages FAILED$extra ($(( $(date +%s) - T0 )) s)"
  fi
}

# The Blender versions whose Python (3.11 or 3.13, tools/envs.sh) exists here; the others are not run.
RUN_BLENDERS=()
declare -A NEEDS=() HAVE=() MISSING=()  # version -> its Python; Python -> found?; -> versions not run
for v in "${BLENDERS[@]}"; do
  NEEDS[$v]="$(bash tools/envs.sh --python-version "bpy-$v")" || exit 2
  py="${NEEDS[$v]}"
  if [ -z "${HAVE[$py]:-}" ]; then
    HAVE[$py]=no
    if bash tools/envs.sh --python "bpy-$v" >/dev/null; then HAVE[$py]=yes; fi
  fi
  if [ "${HAVE[$py]}" = yes ]; then
    RUN_BLENDERS+=("$v")
  else
    MISSING[$py]+=" $v"
  fi
done
for py in "${!MISSING[@]}"; do
  echo "test.sh: no Python $py found (PYTHON${py/./}, python$py on the PATH, pyenv): Blender${MISSING[$py]} not run"
done

envs=(core)
[ "$NP2" = 0 ] || envs+=(core-np2)
for v in "${RUN_BLENDERS[@]}"; do envs+=("bpy-$v"); done
if ! run_stage "environments" bash tools/envs.sh "${envs[@]}"; then
  summary
  exit 1
fi

run_stage "ruff check" "$VENVS/core/bin/ruff" check .

pytest_stage "pure tests (tests/core)" "$VENVS/core/bin/python" tests/core
if [ "$NP2" != 0 ]; then
  pytest_stage "pure tests, numpy 2 (tests/core)" "$VENVS/core-np2/bin/python" tests/core
fi

if [ ${#RUN_BLENDERS[@]} -gt 0 ]; then
  run_stage "build + validate extension" "$VENVS/bpy-${RUN_BLENDERS[-1]}/bin/python" tools/build.py
else
  not_run "build + validate extension" "no bpy environment"
fi

for v in "${BLENDERS[@]}"; do
  if [[ " ${RUN_BLENDERS[*]} " == *" $v "* ]]; then
    pytest_stage "Blender $v tests (tests/blender)" "$VENVS/bpy-$v/bin/python" tests/blender
  else
    not_run "Blender $v tests (tests/blender)" "no Python ${NEEDS[$v]}"
  fi
done

# --- issue 22: the Flamenco job type compiled in goja, the Manager's engine (tools/goja.sh) ---
run_stage "Flamenco job type in goja" bash tools/goja.sh check

summary
[ "$FAILED" -eq 0 ]
