"""Missing optional modules are marked once: lookups return None, imports still fail, installed ones are untouched."""

import importlib.util
import sys

import pytest

from esdrl.optional_modules import mark_missing

ABSENT = "esdrl_test_no_such_module"


@pytest.fixture
def absent():
    yield ABSENT
    sys.modules.pop(ABSENT, None)


def test_a_missing_module_is_marked_and_still_fails_to_import(absent):
    assert mark_missing((absent, "json")) == [absent]
    assert sys.modules[absent] is None
    assert importlib.util.find_spec(absent) is None
    with pytest.raises(ImportError):
        importlib.import_module(absent)


def test_installed_modules_are_left_alone():
    before = sys.modules.get("email")
    assert mark_missing(("email", "json")) == []
    assert sys.modules.get("email") is before and importlib.util.find_spec("json") is not None


def test_importing_esdrl_marks_pandas_unless_it_is_installed():
    import esdrl  # noqa: F401  (marks on import)

    # marked (None) when missing; when installed, left to be found (or already imported)
    assert "pandas" in sys.modules or importlib.util.find_spec("pandas") is not None
    assert sys.modules.get("pandas", "left alone") is None or importlib.util.find_spec("pandas") is not None
