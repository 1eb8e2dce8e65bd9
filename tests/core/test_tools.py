"""tools/test.sh's skip accounting (tools/skips.sh) on a real pytest run; no test path leaves the repo."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_skips_are_counted_and_only_opt_ins_pass(tmp_path):
    (tmp_path / "conftest.py").write_text((REPO / "tests" / "conftest.py").read_text())
    (tmp_path / "test_x.py").write_text(
        "import pytest\n"
        "def test_runs():\n    pass\n"
        "@pytest.mark.opt_in('INGRESS_NEVER_SET_X', reason='a slow one')\n"
        "def test_slow():\n    pass\n"
        "@pytest.mark.parametrize('k', [1, 2])\n"
        "def test_forgotten(k):\n    pytest.skip('no data beside the repo')\n"
    )
    log = tmp_path / "log.txt"
    cmd = [sys.executable, "-m", "pytest", str(tmp_path), "-q", "-rfEs", "-p", "no:cacheprovider"]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    log.write_text(run.stdout)
    out = subprocess.run(
        ["bash", "-c", f'source "{REPO}/tools/skips.sh"; skip_report "{log}"; echo "$SKIPS_TEXT|$BAD_SKIPS"; '
                       'printf "%s\\n" "${SKIP_LINES[@]}"'],
        capture_output=True, text=True, check=True).stdout
    first, *lines = out.splitlines()
    assert first == "3 skipped (1 opt-in), 0 xfailed (0 loose)|2"
    assert any("opt-in: a slow one; set INGRESS_NEVER_SET_X=1 to run it" in ln for ln in lines)
    assert any(ln.strip().startswith("2 x NOT OPT-IN: no data beside the repo") for ln in lines)


def test_no_test_reads_outside_the_repo():
    """No test, tool or benchmark names a path beside the checkout (../shared and the like)."""
    pattern = re.compile(r"""(\.\./shared|\.parent\s*/\s*["']shared|["']/work/)""")
    hits = []
    for folder in ("tests", "tools", "benchmarks"):
        for path in (REPO / folder).rglob("*"):
            if path.suffix in (".py", ".sh") and path.name != Path(__file__).name:
                for no, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                    if pattern.search(line):
                        hits.append(f"{path.relative_to(REPO)}:{no}: {line.strip()}")
    assert not hits, hits
