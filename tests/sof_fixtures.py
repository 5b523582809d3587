"""Random plants covering every feature of the cost (imported by the tests)."""

from __future__ import annotations

import numpy as np

from lmi_sof import Plant, SOFProblem


def random_plant_problem(seed: int, *, n=6, m=2, p=3, md=2, mn=3, r=4, dyu=True,
                         setting="stochastic", mask=None, feedthrough="ignore") -> SOFProblem:
    """A random stable plant with cross weights, correlated noise and optional ``Dyu``."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    plant = Plant(A=A, Bu=rng.standard_normal((n, m)), Bd=rng.standard_normal((n, md)),
                  Cy=rng.standard_normal((p, n)),
                  Dyu=0.1 * rng.standard_normal((p, m)) if dyu else None,
                  Dyd=rng.standard_normal((p, md)), Dyn=rng.standard_normal((p, mn)),
                  Cz=rng.standard_normal((r, n)), Dzu=rng.standard_normal((r, m)))
    L = rng.standard_normal((md + mn, md + mn))
    W = L @ L.T
    return SOFProblem.from_plant(plant, setting=setting, Wzz=np.diag(rng.uniform(0.5, 2, r)),
                                 Wuu=0.7 * np.eye(m), Wdd=W[:md, :md], Wdn=W[:md, md:],
                                 Wnn=W[md:, md:], mask=mask, feedthrough=feedthrough)
