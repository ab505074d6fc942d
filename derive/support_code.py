"""The text of ``generated/_support.py``: argument handling and batch blocks shared by the
generated functions (emitted verbatim by :mod:`trilayer.derive.emit`)."""

__all__ = ["SUPPORT"]

SUPPORT = '''\
"""Argument handling and batch blocks shared by the generated functions."""

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence

import numpy
from numpy.typing import ArrayLike

#: Batch elements per block of :func:`batch_blocks`: a block's few monomial rows (128 KiB each)
#: stay in a core's cache while the block's outputs are written.
BLOCK = 16384


def broadcast_arguments(function: str, arguments: Mapping[str, ArrayLike], positive: tuple[str, ...] = (),
                        nonnegative: tuple[str, ...] = ()) -> tuple[list[numpy.ndarray], tuple[int, ...]]:
    """Convert the arguments of ``function`` to float arrays, check them, broadcast their shapes.

    Every argument must be finite; those named in ``positive`` (``nonnegative``) must be ``> 0``
    (``>= 0``), as the derivation assumed.

    Raises
    ------
    TypeError
        If an argument is not a real number or an array of real numbers.
    ValueError
        If an argument is not finite or has the wrong sign, or the shapes do not broadcast.
    """
    arrays = []
    for name, value in arguments.items():
        array = numpy.asarray(value)
        if array.dtype.kind not in "iuf":
            raise TypeError(f"{function}: argument {name!r} must be a real number or an array of "
                            f"real numbers, got {type(value).__name__} of dtype {array.dtype}")
        array = array.astype(numpy.float64, copy=False)
        if array.size:
            # two reductions, no temporaries: min and max propagate NaN, so NaN fails every test
            low, high = array.min(), array.max()
            if name in positive:
                ok, expected = low > 0, "finite and > 0"
            elif name in nonnegative:
                ok, expected = low >= 0, "finite and >= 0"
            else:
                ok, expected = low > -numpy.inf, "finite"
            if not (ok and high < numpy.inf):
                bad = ~numpy.isfinite(array) | ((array <= 0) if name in positive else
                                                (array < 0) if name in nonnegative else False)
                raise ValueError(f"{function}: argument {name!r} must be {expected}, "
                                 f"got {float(array[bad].flat[0])!r}")
        arrays.append(array)
    try:
        batch = numpy.broadcast_shapes(*(array.shape for array in arrays))
    except ValueError:
        shapes = ", ".join(f"{name} {array.shape}" for name, array in zip(arguments, arrays))
        raise ValueError(f"{function}: argument shapes do not broadcast together: {shapes}; "
                         "the batch axes of all arguments must be broadcast-compatible") from None
    return arrays, batch


def batch_blocks(arguments: Sequence[numpy.ndarray], outputs: Sequence[numpy.ndarray], batch: tuple[int, ...],
                 n_terms: int, shaped: bool = False
                 ) -> Iterator[tuple[list[numpy.ndarray], tuple[numpy.ndarray, ...], numpy.ndarray]]:
    """Walk the flattened batch in blocks of :data:`BLOCK` elements.

    Yields, per block, the arguments (0-d for a single value, else their slice of the flattened
    batch), views of the outputs (an output of shape ``(*shape, *batch)``, freshly allocated, is
    seen as ``(prod(shape), block)``, or ``(*shape, block)`` with ``shaped``) and an
    uninitialised ``(n_terms, block)`` array for the block's monomials, reused from block to block.
    """
    total = math.prod(batch)
    flat = [a.reshape(()) if a.size == 1 else numpy.broadcast_to(a, batch).reshape(total) for a in arguments]
    shapes = [out.shape[:out.ndim - len(batch)] for out in outputs]
    rows = [out.reshape(math.prod(shape), total) for out, shape in zip(outputs, shapes)]
    terms = numpy.empty((n_terms, min(total, BLOCK)))
    for start in range(0, total, BLOCK):
        stop = min(start + BLOCK, total)
        views = tuple(r[:, start:stop].reshape(shape + (stop - start,)) if shaped else r[:, start:stop]
                      for r, shape in zip(rows, shapes))
        yield [a if a.ndim == 0 else a[start:stop] for a in flat], views, terms[:, :stop - start]


@contextlib.contextmanager
def float_errors_raise(function: str) -> Iterator[None]:
    """Inside: a float64 overflow, division by zero or invalid operation raises ``ValueError``.

    The arguments are finite and in their domain, but a monomial can still overflow (and a zero
    coefficient times ``inf`` would give NaN); numpy checks its floating-point flags after every
    operation anyway, so this costs nothing per element.

    Raises
    ------
    ValueError
        If such an operation happens inside the block, naming ``function``.
    """
    try:
        with numpy.errstate(over="raise", divide="raise", invalid="raise"):
            yield
    except FloatingPointError as error:
        raise ValueError(f"{function}: the arguments make a term of the result leave float64 ({error})") from None
'''
