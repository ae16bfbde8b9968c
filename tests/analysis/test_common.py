"""Tests for soie.analysis._common."""

from __future__ import annotations

import pytest

from soie._errors import InputError
from soie.analysis._common import as_names


def test_one_name_or_several() -> None:
    assert as_names("cost", "dv") == ["cost"]
    assert as_names(("a", "b"), "within") == ["a", "b"]
    assert as_names([], "between") == []


def test_non_string_names_are_rejected_with_the_argument_name() -> None:
    with pytest.raises(InputError, match=r"within must be column names \(strings\); got 3"):
        as_names(["a", 3], "within")  # type: ignore[list-item]
