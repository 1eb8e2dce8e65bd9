"""tools/skips.sh's xfail accounting on a real pytest run: every xfail counted with its reason, and each
one that could never turn red (not strict, run=False, imperative pytest.xfail()) named as loose."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

_TESTS = '''\
import pytest
def test_runs():
    pass
@pytest.mark.xfail(strict=True, reason="known gap a")
def test_strict():
    assert 0
@pytest.mark.parametrize("k", [1, 2])
@pytest.mark.xfail(strict=True, reason="known gap b")
def test_strict_param(k):
    assert 0
@pytest.mark.xfail(run=False, reason="never run")
def test_not_run():
    assert 0
@pytest.mark.xfail(reason="lenient")
def test_not_strict():
    pass
def test_imperative():
    pytest.xfail("gave up")
'''


def _report(tmp_path: Path, tests: str) -> tuple[str, int, int, list[str]]:
    (tmp_path / "conftest.py").write_text((REPO / "tests" / "conftest.py").read_text())
    (tmp_path / "test_x.py").write_text(tests)
    # The same -r letters as tools/test.sh's pytest_stage.
    cmd = [sys.executable, "-m", "pytest", str(tmp_path), "-q", "-rfEsxX", "-p", "no:cacheprovider"]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    log = tmp_path / "log.txt"
    log.write_text(run.stdout)
    out = subprocess.run(
        ["bash", "-c", f'source "{REPO}/tools/skips.sh"; skip_report "{log}"; '
                       'echo "$SKIPS_TEXT|$BAD_SKIPS|$BAD_XFAILS"; printf "%s\\n" "${SKIP_LINES[@]}"'],
        capture_output=True, text=True, check=True).stdout
    first, *lines = out.splitlines()
    text, bad_skips, bad_xfails = first.split("|")
    return text, int(bad_skips), int(bad_xfails), lines


def test_xfails_counted_per_reason_and_loose_ones_named(tmp_path):
    text, bad_skips, bad_xfails, lines = _report(tmp_path, _TESTS)
    # 5 xfailed: strict (1), strict_param (2), not_run (1), imperative (1); the lenient one XPASSes.
    assert text == "0 skipped (0 opt-in), 5 xfailed (3 loose)"
    assert bad_skips == 0
    assert bad_xfails == 3
    assert "    2 x xfail: known gap b" in lines
    assert "    1 x xfail: known gap a" in lines
    loose = [ln for ln in lines if "LOOSE XFAIL" in ln]
    assert len(loose) == 3
    assert any("test_not_run - run=False: never run" in ln for ln in loose)
    assert any("test_not_strict - not strict: lenient" in ln for ln in loose)
    assert any("test_imperative - imperative pytest.xfail(): gave up" in ln for ln in loose)
    assert not any("test_strict" in ln for ln in loose)


def test_strict_xfails_only_are_not_loose(tmp_path):
    only_strict = _TESTS.split("@pytest.mark.xfail(run=False")[0]
    text, _, bad_xfails, lines = _report(tmp_path, only_strict)
    assert text == "0 skipped (0 opt-in), 3 xfailed (0 loose)"
    assert bad_xfails == 0
    assert not any("LOOSE" in ln for ln in lines)


def test_test_sh_fails_a_stage_on_loose_xfails():
    """The stage verdict uses BAD_XFAILS and the pytest run asks for the xfail lines (-rxX)."""
    script = (REPO / "tools" / "test.sh").read_text()
    assert '"$BAD_XFAILS" -gt 0' in script
    assert "-rfEsxX" in script
