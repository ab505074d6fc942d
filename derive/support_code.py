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
    arrays, batch, check = broadcast_for_blocks(function, arguments, positive, nonnegative)
    for i, name, expected in check.deferred:
        check_values(function, name, arrays[i], expected)
    return arrays, batch


def broadcast_for_blocks(function: str, arguments: Mapping[str, ArrayLike], positive: tuple[str, ...] = (),
                         nonnegative: tuple[str, ...] = ()
                         ) -> tuple[list[numpy.ndarray], tuple[int, ...], "BlockCheck"]:
    """:func:`broadcast_arguments` for a function that walks :func:`batch_blocks`: the values of
    an argument as large as the batch are checked block by block instead (pass the returned
    :class:`BlockCheck` as ``batch_blocks(check=...)``), so that a block of it is read from memory
    once, for the check and the arithmetic, not once more before; a single value or an argument
    broadcast across the batch is checked here, once.

    Raises
    ------
    TypeError, ValueError
        As :func:`broadcast_arguments` (a bad value of a batch-sized argument: from ``batch_blocks``).
    """
    arrays = []
    for name, value in arguments.items():
        array = numpy.asarray(value)
        if array.dtype.kind not in "iuf":
            raise TypeError(f"{function}: argument {name!r} must be a real number or an array of "
                            f"real numbers, got {type(value).__name__} of dtype {array.dtype}")
        arrays.append(array.astype(numpy.float64, copy=False))
    try:
        batch = numpy.broadcast_shapes(*(array.shape for array in arrays))
    except ValueError:
        shapes = ", ".join(f"{name} {array.shape}" for name, array in zip(arguments, arrays))
        raise ValueError(f"{function}: argument shapes do not broadcast together: {shapes}; "
                         "the batch axes of all arguments must be broadcast-compatible") from None
    total, deferred = math.prod(batch), []
    for i, (name, array) in enumerate(zip(arguments, arrays)):
        expected = ("finite and > 0" if name in positive else "finite and >= 0" if name in nonnegative
                    else "finite")
        if array.size == total > 1:
            deferred.append((i, name, expected))
        else:
            check_values(function, name, array, expected)
    return arrays, batch, BlockCheck(function, tuple(deferred))


def check_values(function: str, name: str, array: numpy.ndarray, expected: str) -> None:
    """Raise ``ValueError`` naming ``function``, ``name`` and the first offending value unless every
    value of ``array`` is as ``expected`` (``"finite"``, ``"finite and > 0"``, ``"finite and >= 0"``)."""
    if not array.size:
        return
    # two reductions, no temporaries: min and max propagate NaN, so NaN fails every test
    low, high = array.min(), array.max()
    ok = low > 0 if expected == "finite and > 0" else low >= 0 if expected == "finite and >= 0" else low > -numpy.inf
    if not (ok and high < numpy.inf):
        bad = ~numpy.isfinite(array) | ((array <= 0) if expected == "finite and > 0" else
                                        (array < 0) if expected == "finite and >= 0" else False)
        raise ValueError(f"{function}: argument {name!r} must be {expected}, got {float(array[bad].flat[0])!r}")


class BlockCheck:
    """The value checks :func:`broadcast_for_blocks` leaves to :func:`batch_blocks`.

    Parameters
    ----------
    function : str
        The function's name, for the error.
    deferred : tuple of (int, str, str)
        Per batch-sized argument: its position, its name and what its values must be (see
        :func:`check_values`).
    """

    def __init__(self, function: str, deferred: tuple[tuple[int, str, str], ...]) -> None:
        self.function, self.deferred = function, deferred

    def __call__(self, block: Sequence[numpy.ndarray]) -> None:
        """Check one block of the arguments."""
        for i, name, expected in self.deferred:
            check_values(self.function, name, block[i], expected)


def batch_blocks(arguments: Sequence[numpy.ndarray], outputs: Sequence[numpy.ndarray], batch: tuple[int, ...],
                 n_terms: int, shaped: bool = False, check: BlockCheck | None = None
                 ) -> Iterator[tuple[list[numpy.ndarray], tuple[numpy.ndarray, ...], numpy.ndarray]]:
    """Walk the flattened batch in blocks of :data:`BLOCK` elements.

    Yields, per block, the arguments (0-d for a single value, else their slice of the flattened
    batch), views of the outputs (an output of shape ``(*shape, *batch)``, freshly allocated, is
    seen as ``(prod(shape), block)``, or ``(*shape, block)`` with ``shaped``) and an
    uninitialised ``(n_terms, block)`` array for the block's monomials, reused from block to block.
    ``check`` (from :func:`broadcast_for_blocks`) checks each block's arguments before it is yielded.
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
        block = [a if a.ndim == 0 else a[start:stop] for a in flat]
        if check is not None:
            check(block)
        yield block, views, terms[:, :stop - start]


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
