"""The interface every controller element implements.

:class:`Element` is what a :class:`~trilayer.runtime.qft.controller.Controller` multiplies: its
response, poles and zeros, polynomial factors, and the log-parameters loop shaping refines. The
concrete elements are in :mod:`trilayer.runtime.qft.elements` (which re-exports ``Element``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Element"]


class Element:
    """Common interface of the controller elements (frozen dataclasses)."""

    def response(self, s: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The element's factor at complex points.

        Parameters
        ----------
        s : numpy.ndarray
            Complex points (any shape).

        Returns
        -------
        numpy.ndarray
            Complex, shape of ``s``.
        """
        raise NotImplementedError

    def zeros(self) -> np.ndarray:
        """Zeros of the element (complex array)."""
        return np.zeros(0, complex)

    def poles(self) -> np.ndarray:
        """Poles of the element (complex array)."""
        return np.zeros(0, complex)

    def zpk_gain(self) -> float:
        """Factor that turns the monic zpk form of this element into its Bode form."""
        return 1.0

    def num_factors(self) -> tuple[np.ndarray, ...]:
        """Monic numerator factors (descending coefficients, degree 1 or 2)."""
        return ()

    def den_factors(self) -> tuple[np.ndarray, ...]:
        """Monic denominator factors (descending coefficients, degree 1 or 2)."""
        return ()

    # refinement in log coordinates: only parameters whose sign is positive are free
    def to_params(self) -> np.ndarray:
        """Free parameters in the refinement's coordinates (log frequencies, logit of zeta)."""
        return np.zeros(0)

    def from_params(self, p: np.ndarray) -> "Element":
        """The element with the free parameters ``p`` (inverse of :meth:`to_params`).

        Parameters
        ----------
        p : numpy.ndarray
            Free parameters, as :meth:`to_params` returns them.

        Returns
        -------
        Element
        """
        return self

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The factor of ``from_params(p[b])`` at ``s`` for a batch of parameter vectors at once
        (the loop shaper's vectorised merit; no element objects are built).

        Parameters
        ----------
        p : numpy.ndarray
            Free parameters, shape ``(batch, n)`` with ``n = to_params().size``.
        s : numpy.ndarray
            Complex points, shape ``(n_s,)``.

        Returns
        -------
        numpy.ndarray
            Complex, shape ``(batch, n_s)``.
        """
        return np.broadcast_to(self.response(s), (p.shape[0],) + s.shape)
