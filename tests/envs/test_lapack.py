"""envs.lapack against numba's own np.linalg and @: the same library calls, so the same bits."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from envs import lapack


@njit(cache=False)
def _direct(matrix, vector, work):  # type: ignore[no-untyped-def]
    n = matrix.shape[0]
    inverse = np.empty((n, n)).T
    lapack.inverse(matrix, inverse, work)
    column_major, row_major = np.empty(n), np.empty(n)
    lapack.multiply(inverse, vector, column_major, work)
    lapack.multiply(matrix, vector, row_major, work)
    form = lapack.quadratic_form_of_inverse(matrix, vector, work)
    return inverse, column_major, row_major, form


@njit(cache=False)
def _through_numba(matrix, vector):  # type: ignore[no-untyped-def]
    n = matrix.shape[0]
    inverse = np.empty((n, n)).T
    inverse[:] = np.linalg.inv(matrix)
    column_major, row_major = np.empty(n), np.empty(n)
    column_major[:] = inverse @ vector
    row_major[:] = matrix @ vector
    return inverse, column_major, row_major, float(vector @ np.linalg.solve(matrix, vector))


def test_the_direct_calls_give_numbas_bits_on_covariances_of_every_scale() -> None:
    rng = np.random.default_rng(0)
    work = lapack.workspace()
    for trial in range(400):
        n = 2 if trial % 2 else 4
        a = rng.normal(size=(n, n))
        matrix = (a @ a.T + rng.random() * np.eye(n)) * 10.0 ** rng.uniform(-8, 3)
        if trial % 3 == 0:
            matrix = a  # not symmetric either
        vector = rng.normal(size=n)
        for ours, numbas in zip(
            _direct(matrix, vector, work), _through_numba(matrix, vector), strict=True
        ):
            assert np.array_equal(ours, numbas), trial


def test_singular_and_non_finite_matrices_raise_as_numba_does() -> None:
    work = lapack.workspace()
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        _direct(np.zeros((2, 2)), np.ones(2), work)
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        _direct(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2), work)
