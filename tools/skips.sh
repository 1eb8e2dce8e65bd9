# Skip and xfail accounting for tools/test.sh (sourced; tests/core/test_tools.py checks it on a real pytest run).
#
# skip_report LOG (a pytest log run with -rsxX): sets
#   SKIPS_TEXT  "N skipped (K opt-in), M xfailed (L loose)";
#   SKIP_LINES  one line per skip ("n x reason") and per xfail reason ("n x xfail: reason");
#   BAD_SKIPS   skips that are not an opt-in;
#   BAD_XFAILS  xfails that can never turn red (not strict, run=False, imperative pytest.xfail()), from the
#               "LOOSE XFAIL nodeid - why" lines tests/conftest.py prints; each is listed in SKIP_LINES.
skip_report() {
  local log="$1" total=0 optin=0 xfails=0 n reason
  BAD_SKIPS=0
  BAD_XFAILS=0
  SKIP_LINES=()
  while IFS= read -r line; do
    n="$(sed -E 's/^SKIPPED \[([0-9]+)\].*/\1/' <<< "$line")"
    reason="$(sed -E 's/^SKIPPED \[[0-9]+\] [^ ]*:[0-9]+: //; s/^SKIPPED \[[0-9]+\] //' <<< "$line")"
    total=$((total + n))
    if [[ "$reason" == opt-in:* ]]; then
      optin=$((optin + n))
    else
      BAD_SKIPS=$((BAD_SKIPS + n))
      reason="NOT OPT-IN: $reason"
    fi
    SKIP_LINES+=("    $n x $reason")
  done < <(grep -E '^SKIPPED \[[0-9]+\]' "$log")
  # XFAIL lines are one per test ("XFAIL path::name[param] - reason"): grouped by reason, as skips are.
  while IFS= read -r line; do
    n="${line%% *}"
    xfails=$((xfails + n))
    SKIP_LINES+=("    $n x xfail: ${line#* }")
  done < <(grep -E '^XFAIL ' "$log" | sed -E 's/^XFAIL [^ ]+( - )?//; s/^reason: //' | sort | uniq -c \
           | sed -E 's/^ *//')
  while IFS= read -r line; do
    BAD_XFAILS=$((BAD_XFAILS + 1))
    SKIP_LINES+=("    LOOSE XFAIL (can never fail): ${line#LOOSE XFAIL }")
  done < <(grep -E '^LOOSE XFAIL ' "$log")
  SKIPS_TEXT="$total skipped ($optin opt-in), $xfails xfailed ($BAD_XFAILS loose)"
}
