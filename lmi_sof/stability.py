"""The closed-loop stability test, stated once for the whole package.

A continuous-time closed loop ``A_cl = A - B G C`` is stable when every eigenvalue
has a negative real part. Two numbers matter:

* the **spectral abscissa** ``alpha = max Re(lambda)`` (stable iff ``alpha < 0``);
* the **size of the spectrum** ``rho = max |lambda|`` (the spectral radius), the
  scale against which ``alpha`` is judged.

A loop is called **marginal** when ``alpha >= -MARGINAL_RTOL * rho``: it is stable
in floating point, but its stability margin is below what the computed eigenvalues
can resolve. The threshold is ``sqrt(eps) ~ 1.5e-8`` relative because an eigenvalue
of a (nearly) defective matrix -- a double pole, common at a constrained optimum
where the cost pushes poles together -- moves by ``O(sqrt(eps) * rho)`` under a
rounding-size perturbation of ``A_cl``; an abscissa smaller than that carries no
information about the sign. The spectral radius is used (rather than ``||A_cl||``)
because it is invariant under a change of state coordinates: aeroelastic models
with badly scaled states have ``||A_cl||`` many orders above their eigenvalues.
Both ``alpha`` and ``rho`` scale with time units, so the test is invariant to
those too.

Example: Newton on COMPleib HE3 ends at ``alpha = -8.7e-11`` with ``rho ~ 10``:
stable, but marginal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MARGINAL_RTOL", "StabilityMargin", "spectral_abscissa", "stability_margin",
           "is_stable"]

#: Relative stability margin below which a loop is "marginal" (see the module docstring).
MARGINAL_RTOL = float(np.sqrt(np.finfo(float).eps))


@dataclass(frozen=True)
class StabilityMargin:
    """Stability of one closed-loop matrix.

    Attributes
    ----------
    abscissa : float
        ``max Re(lambda(A_cl))`` (``inf`` if the matrix is not finite).
    radius : float
        ``max |lambda(A_cl)|``, the scale of the spectrum.
    stable : bool
        ``abscissa < 0``.
    marginal : bool
        Stable, but ``abscissa >= -MARGINAL_RTOL * radius``.
    """

    abscissa: float
    radius: float
    stable: bool
    marginal: bool

    @property
    def relative_margin(self) -> float:
        """``-abscissa / radius`` (``inf`` for the zero matrix, which is not stable anyway)."""
        if self.radius == 0:
            return -np.inf if self.abscissa >= 0 else np.inf
        return -self.abscissa / self.radius

    def describe(self) -> str:
        """A short sentence for result messages."""
        if not self.stable:
            return f"the closed loop is not stable (spectral abscissa {self.abscissa:.3g})"
        if self.marginal:
            return (f"the closed loop has no stability margin worth the name: spectral abscissa "
                    f"{self.abscissa:.3g} against a spectrum of size {self.radius:.3g} "
                    f"(relative {self.relative_margin:.2g} < {MARGINAL_RTOL:.2g})")
        return f"the closed loop is stable (spectral abscissa {self.abscissa:.3g})"


def stability_margin(A_cl: np.ndarray, *, eigenvalues: np.ndarray | None = None) -> StabilityMargin:
    """Spectral abscissa, spectral radius and the stable / marginal verdict of ``A_cl``.

    Parameters
    ----------
    A_cl : (n, n) array_like
        Closed-loop state matrix.
    eigenvalues : array_like, optional
        Its eigenvalues, when already known (e.g. from a Schur form).
    """
    A_cl = np.asarray(A_cl, dtype=float)
    if eigenvalues is None:
        if A_cl.size == 0:
            return StabilityMargin(-np.inf, 0.0, True, False)
        if not np.all(np.isfinite(A_cl)):
            return StabilityMargin(np.inf, np.inf, False, False)
        eigenvalues = np.linalg.eigvals(A_cl)
    lam = np.asarray(eigenvalues)
    if lam.size == 0:
        return StabilityMargin(-np.inf, 0.0, True, False)
    alpha = float(np.max(lam.real))
    rho = float(np.max(np.abs(lam)))
    stable = bool(alpha < 0)
    marginal = stable and alpha >= -MARGINAL_RTOL * rho
    return StabilityMargin(alpha, rho, stable, bool(marginal))


def spectral_abscissa(A_cl: np.ndarray) -> float:
    """``max Re(lambda(A_cl))`` (``inf`` for a non-finite matrix)."""
    return stability_margin(A_cl).abscissa


def is_stable(A_cl: np.ndarray) -> bool:
    """Whether every eigenvalue of ``A_cl`` has a negative real part."""
    return stability_margin(A_cl).stable
