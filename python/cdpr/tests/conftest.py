"""The module's tests run against the installed wheel (scripts/python-module.sh makes a clean
venv with it), from any directory: nothing here needs the repository's built binaries, only
its pinned outputs (tests/golden/)."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
GOLDEN = REPO / "tests" / "golden"

# Ray, where a test starts it: on this machine only, no usage report.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


@pytest.fixture
def golden():
    return GOLDEN


def pytest_configure(config):
    # Nevergrad 1.0.12's metamodel takes float() of a one-element array (deprecated in numpy 1.25):
    # hundreds of the same warning, none of them ours.
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning:nevergrad.*")
