"""The Python package's tests (run by ../test.sh after `maturin develop`): the CLI binary
they compare with, scratch folders, and one closing line in cargo's format so that the
project's test command sums both suites."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """The `wetdem` command line of this checkout (cargo's release build)."""
    exe = os.environ.get("WETDEM_BIN") or str(ROOT / "target" / "release" / "wetdem")
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release", "--bin", "wetdem"], cwd=ROOT, check=True)
    return exe


def pytest_terminal_summary(terminalreporter):
    passed = len(terminalreporter.stats.get("passed", []))
    failed = len(terminalreporter.stats.get("failed", [])) + len(terminalreporter.stats.get("error", []))
    verdict = "ok" if failed == 0 else "FAILED"
    terminalreporter.write_line(f"test result: {verdict}. {passed} passed; {failed} failed; 0 ignored (pytest)")
