"""LAPACK and BLAS on the CTE's 2x2 and 4x4 matrices, from compiled code, without numba's wrappers.

numba's ``np.linalg.inv``, ``np.linalg.solve`` and ``@`` call scipy's LAPACK and BLAS
(``scipy.linalg.cython_lapack`` and ``cython_blas``), but around each call they allocate a
Fortran-order copy, a pivot array and a result, query ``dgetri`` for its workspace and
``malloc`` it: on matrices this small that costs as much as the arithmetic. The functions here
make the same library calls with the same arguments (the same routines, the same column-major
data, the same ``trans`` flags, a workspace at least as large as the query's answer, so
``dgetri`` takes the same path) into buffers the caller allocates once, so their results are
numba's to the bit. They raise numba's errors on non-finite or singular input.

The library's functions are bound by symbol name (``llvmlite.binding.add_symbol``) at import,
as numba binds its own helpers, so cached kernels stay valid across processes.
"""

from __future__ import annotations

import ctypes
import sys
from typing import Any

import llvmlite.binding
import numpy as np
import scipy.linalg.cython_blas
import scipy.linalg.cython_lapack
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic, overload
from numpy.typing import NDArray

_PREFIX = "nmpfc_tracking_"
_FUNCTIONS = {
    scipy.linalg.cython_lapack: ("dgetrf", "dgetri", "dgesv"),
    scipy.linalg.cython_blas: ("dgemv", "ddot"),
}

WORKSPACE_DOUBLES = 22 + 1024
"""Length of a :data:`Workspace`'s ``buffer``: a 4x4 matrix, a 4-vector, two scalars and a
``dgetri`` workspace of 1024 doubles, above the 4 x (block size 64) its query asks for."""
INTEGERS = 16
"""Length of a :data:`Workspace`'s ``int32`` ``integers`` (sizes, pivots, status)."""
Workspace = tuple[NDArray[np.float64], NDArray[np.int32]]
"""``(buffer, integers)``, the buffers every function here takes (:func:`workspace`); their
contents on entry never matter."""


def _capsule_address(capsule: Any) -> int:
    name = ctypes.pythonapi.PyCapsule_GetName
    name.restype, name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    pointer = ctypes.pythonapi.PyCapsule_GetPointer
    pointer.restype, pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return int(pointer(capsule, name(capsule)))


def _bind_symbols() -> None:
    for module, names in _FUNCTIONS.items():
        for function in names:
            address = _capsule_address(module.__pyx_capi__[function])  # type: ignore[attr-defined]
            llvmlite.binding.add_symbol(_PREFIX + function, address)


_bind_symbols()

_DOUBLE = ir.DoubleType()
_POINTER = ir.IntType(8).as_pointer()


def _codegen(name: str, returns_double: bool) -> Any:
    """Code calling the library's ``name`` with the arguments (addresses) as pointers."""

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        function_type = ir.FunctionType(
            _DOUBLE if returns_double else ir.VoidType(), [_POINTER] * len(args)
        )
        callee = cgutils.get_or_insert_function(builder.module, function_type, _PREFIX + name)
        value = builder.call(callee, [builder.inttoptr(a, _POINTER) for a in args])
        return value if returns_double else context.get_dummy_value()

    return codegen


def _type_dgetrf(typingctx: Any, m: Any, n: Any, a: Any, lda: Any, ipiv: Any, info: Any) -> Any:
    return types.void(*[types.intp] * 6), _codegen("dgetrf", False)


_dgetrf: Any = intrinsic(_type_dgetrf)


def _type_dgetri(
    typingctx: Any, n: Any, a: Any, lda: Any, ipiv: Any, work: Any, lwork: Any, info: Any
) -> Any:
    return types.void(*[types.intp] * 7), _codegen("dgetri", False)


_dgetri: Any = intrinsic(_type_dgetri)


def _type_dgesv(
    typingctx: Any, n: Any, nrhs: Any, a: Any, lda: Any, ipiv: Any, b: Any, ldb: Any, info: Any
) -> Any:
    return types.void(*[types.intp] * 8), _codegen("dgesv", False)


_dgesv: Any = intrinsic(_type_dgesv)


def _type_dgemv(
    typingctx: Any,
    trans: Any,
    m: Any,
    n: Any,
    alpha: Any,
    a: Any,
    lda: Any,
    x: Any,
    incx: Any,
    beta: Any,
    y: Any,
    incy: Any,
) -> Any:
    return types.void(*[types.intp] * 11), _codegen("dgemv", False)


_dgemv: Any = intrinsic(_type_dgemv)


def _type_ddot(typingctx: Any, n: Any, x: Any, incx: Any, y: Any, incy: Any) -> Any:
    return types.float64(*[types.intp] * 5), _codegen("ddot", True)


_ddot: Any = intrinsic(_type_ddot)


# Slots of the int32 buffer: sizes, status, the trans flag (a char read from an int's low
# byte), then the pivots.
_N, _ONE, _LWORK, _INFO, _TRANS, _PIVOTS = 0, 1, 2, 3, 4, 8
_INT_BYTES, _DOUBLE_BYTES = 4, 8
_LOW_BYTE = 0 if sys.byteorder == "little" else _INT_BYTES - 1
# Slots of the float64 buffer: the column-major matrix, the result vector, alpha and beta,
# then dgetri's workspace.
_RESULT, _SCALARS, _WORK = 16, 20, 22


@njit(cache=True)
def workspace() -> Workspace:  # pragma: no cover - compiled
    """A new :data:`Workspace`, for the caller to allocate once and pass to every call."""
    return np.empty(WORKSPACE_DOUBLES), np.empty(INTEGERS, dtype=np.int32)


@njit(cache=True)
def _column_major(
    matrix: NDArray[np.float64], buffer: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    n = matrix.shape[0]
    for j in range(n):
        for i in range(n):
            value = matrix[i, j]
            if not np.isfinite(value):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
            buffer[i + j * n] = value


@njit(cache=True)
def _prepare(
    matrix: NDArray[np.float64], work: Workspace
) -> tuple[Any, Any]:  # pragma: no cover - compiled
    """Copy ``matrix`` column-major into ``work``'s buffer, set the sizes; the addresses of
    ``work``'s integers and buffer."""
    buffer, integers = work
    _column_major(matrix, buffer)
    integers[_N] = matrix.shape[0]
    integers[_ONE] = 1
    return np.intp(integers.ctypes.data), np.intp(buffer.ctypes.data)


@njit(cache=True)
def _check_status(integers: NDArray[np.int32]) -> None:  # pragma: no cover - compiled
    if integers[_INFO] < 0:
        raise ValueError("LAPACK refused an argument")
    if integers[_INFO] > 0:
        raise np.linalg.LinAlgError("Matrix is singular to machine precision.")


@njit(cache=True)
def inverse(
    matrix: NDArray[np.float64], out: NDArray[np.float64], work: Workspace
) -> None:  # pragma: no cover - compiled
    """``out[:] = np.linalg.inv(matrix)`` for an ``(n, n)`` matrix, n <= 4 (dgetrf, dgetri)."""
    buffer, integers = work
    n = matrix.shape[0]
    ints, data = _prepare(matrix, work)
    integers[_LWORK] = buffer.shape[0] - _WORK
    size, lwork, info = ints, ints + _LWORK * _INT_BYTES, ints + _INFO * _INT_BYTES
    pivots = ints + _PIVOTS * _INT_BYTES
    _dgetrf(size, size, data, size, pivots, info)
    _check_status(integers)
    _dgetri(size, data, size, pivots, data + _WORK * _DOUBLE_BYTES, lwork, info)
    _check_status(integers)
    for j in range(n):
        for i in range(n):
            out[i, j] = buffer[i + j * n]


@njit(cache=True)
def quadratic_form_of_inverse(
    matrix: NDArray[np.float64], vector: NDArray[np.float64], work: Workspace
) -> float:  # pragma: no cover - compiled
    """``vector @ np.linalg.solve(matrix, vector)`` (dgesv, then ddot)."""
    buffer, integers = work
    ints, data = _prepare(matrix, work)
    for i in range(matrix.shape[0]):
        if not np.isfinite(vector[i]):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
        buffer[_RESULT + i] = vector[i]
    size, one, info = ints, ints + _ONE * _INT_BYTES, ints + _INFO * _INT_BYTES
    solution = data + _RESULT * _DOUBLE_BYTES
    _dgesv(size, one, data, size, ints + _PIVOTS * _INT_BYTES, solution, size, info)
    _check_status(integers)
    return _ddot(size, np.intp(vector.ctypes.data), one, solution, one)


def multiply(
    matrix: NDArray[np.float64],
    vector: NDArray[np.float64],
    out: NDArray[np.float64],
    work: Workspace,
) -> None:
    """``out[:] = matrix @ vector`` (dgemv) for a C- or Fortran-contiguous square matrix and a
    contiguous vector; compiled code only."""
    raise NotImplementedError("envs.lapack.multiply runs in compiled code only")


@overload(multiply)
def _multiply_overload(matrix, vector, out, work):  # type: ignore[no-untyped-def]
    # Unannotated: numba compares the typing and implementation signatures, annotations too.
    # numba's matrix @ vector passes a row-major matrix to dgemv transposed and a column-major
    # one as it is: the layout is the array type's, known when compiling.
    if matrix.layout not in ("C", "F") or vector.layout != "C":
        raise TypingError("multiply takes a C- or Fortran-contiguous matrix, a contiguous vector")
    flag = ord("t") if matrix.layout == "C" else ord("n")

    def implementation(matrix, vector, out, work):  # type: ignore[no-untyped-def]
        buffer, integers = work
        n = matrix.shape[0]
        integers[_N] = n
        integers[_ONE] = 1
        integers[_TRANS] = flag
        buffer[_SCALARS] = 1.0
        buffer[_SCALARS + 1] = 0.0
        ints, data = np.intp(integers.ctypes.data), np.intp(buffer.ctypes.data)
        size, one = ints, ints + _ONE * _INT_BYTES
        _dgemv(
            ints + _TRANS * _INT_BYTES + _LOW_BYTE,
            size,
            size,
            data + _SCALARS * _DOUBLE_BYTES,
            np.intp(matrix.ctypes.data),
            size,
            np.intp(vector.ctypes.data),
            one,
            data + (_SCALARS + 1) * _DOUBLE_BYTES,
            data + _RESULT * _DOUBLE_BYTES,
            one,
        )
        for i in range(n):
            out[i] = buffer[_RESULT + i]

    return implementation
