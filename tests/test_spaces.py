"""Conversions between OMPL states and numpy arrays, and the space builders."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ompl import base as ob

from ompl_ext.spaces import (
    array_to_path,
    array_to_state,
    as_state_array,
    make_real_vector_space,
    path_to_array,
    space_bounds,
    state_to_array,
)
from ompl_tamp.errors import InvalidInputError


def test_space_from_bounds_has_those_bounds() -> None:
    space = make_real_vector_space([-1.0, 0.0, 2.0], [1.0, 5.0, 3.0])
    low, high = space_bounds(space)
    np.testing.assert_array_equal(low, [-1, 0, 2])
    np.testing.assert_array_equal(high, [1, 5, 3])
    assert space.getDimension() == 3


@pytest.mark.parametrize(
    ("low", "high"),
    [([0, 0], [1]), ([1.0], [1.0]), ([0.0], [np.inf]), ([], [])],
)
def test_bad_bounds_are_rejected(low: list[float], high: list[float]) -> None:
    with pytest.raises(InvalidInputError):
        make_real_vector_space(low, high)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=7))
def test_state_round_trip(values: list[float]) -> None:
    dim = len(values)
    space = make_real_vector_space([-1e7] * dim, [1e7] * dim)
    state = array_to_state(space, values)
    back = state_to_array(state, dim)
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back, values)


def test_wrong_length_and_nan_are_rejected() -> None:
    space = make_real_vector_space([0, 0], [1, 1])
    with pytest.raises(InvalidInputError, match="expected 2 coordinates"):
        array_to_state(space, [0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match="finite"):
        array_to_state(space, [np.nan, 0.2])
    with pytest.raises(InvalidInputError):
        as_state_array([1.0], 2)


def test_path_round_trip() -> None:
    space = make_real_vector_space([0, 0], [10, 10])
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: True)
    rows = np.array([[0.0, 0.0], [1.5, 2.5], [9.0, 9.5]])
    path = array_to_path(si, rows)
    assert path.getStateCount() == 3
    np.testing.assert_array_equal(path_to_array(path, si), rows)
    np.testing.assert_array_equal(path_to_array(path, 2), rows)
    with pytest.raises(InvalidInputError):
        array_to_path(si, np.zeros((3, 3)))
