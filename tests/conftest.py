"""Shared pytest set-up: the repository root on sys.path, the in-repo test data, the opt-in marker."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = REPO_ROOT / "tests" / "data"
"""Files the tests read (tests/data/PROVENANCE.md says where each comes from and its licence)."""
OPT_IN_PREFIX = "opt-in:"
"""Reason prefix of a skip that is an explicit opt-in (tools/test.sh fails a stage on any other skip)."""
LOOSE_XFAIL = "LOOSE XFAIL"
"""Summary-line prefix of an xfail that can never turn red (not strict, run=False or an imperative
pytest.xfail()); tools/skips.sh counts these lines and tools/test.sh fails the stage on any."""
_LOOSE = pytest.StashKey[dict]()
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "opt_in(env): a slow test that runs only when the environment variable env is set; "
        "otherwise it is skipped with a reason starting 'opt-in:'")


def _loose_xfail(config: pytest.Config, item: pytest.Item) -> str | None:
    """Why this item's xfail marker could hide a regression (None when it is strict and runs)."""
    marker = item.get_closest_marker("xfail")
    if marker is None:
        return None
    reason = marker.kwargs.get("reason", marker.args[1] if len(marker.args) > 1 else "")
    if not marker.kwargs.get("run", True):
        return f"run=False: {reason}"
    if not marker.kwargs.get("strict", config.getini("xfail_strict")):
        return f"not strict: {reason}"
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    import os

    loose = config.stash.setdefault(_LOOSE, {})
    for item in items:
        why = _loose_xfail(config, item)
        if why is not None:
            loose[item.nodeid] = why
        marker = item.get_closest_marker("opt_in")
        if marker is not None:
            env = marker.args[0]
            if not os.environ.get(env):
                why = marker.kwargs.get("reason", "a slow test")
                item.add_marker(pytest.mark.skip(reason=f"{OPT_IN_PREFIX} {why}; set {env}=1 to run it"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """An imperative pytest.xfail() (no marker) is loose too: it passes whatever the code does."""
    outcome = yield
    report = outcome.get_result()
    if getattr(report, "wasxfail", None) is not None and item.get_closest_marker("xfail") is None:
        why = str(report.wasxfail).removeprefix("reason: ")
        item.config.stash.setdefault(_LOOSE, {})[item.nodeid] = f"imperative pytest.xfail(): {why}"


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    for nodeid, why in sorted(config.stash.get(_LOOSE, {}).items()):
        terminalreporter.write_line(f"{LOOSE_XFAIL} {nodeid} - {why}")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The in-repo test data folder (tests/data)."""
    return DATA_DIR


@pytest.fixture(scope="session")
def cmu_clip_path() -> Path:
    """A real CMU motion-capture clip (tests/data/cmu/127_29.bvh)."""
    return DATA_DIR / "cmu" / "127_29.bvh"
