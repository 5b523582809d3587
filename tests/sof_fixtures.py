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


def check_step_derivatives(step, theta, *, h: float = 1e-6, gtol: float = 1e-6,
                           htol: float = 1e-5):
    """Gradient and Hessian of a convex step's objective against central differences.

    ``step`` has ``evaluate``, ``grad`` and ``hess`` (the Riccati steps of
    ``lmi_sof.solvers.lmi``); also checks convexity at ``theta``. Returns the point.
    """
    pt = step.evaluate(theta)
    g, H = step.grad(pt), step.hess(pt)
    E = np.eye(len(theta))
    gf = np.array([(step.evaluate(theta + h * e).phi - step.evaluate(theta - h * e).phi)
                   / (2 * h) for e in E])
    Hf = np.array([(step.grad(step.evaluate(theta + h * e))
                    - step.grad(step.evaluate(theta - h * e))) / (2 * h) for e in E])
    assert np.linalg.norm(g - gf) <= gtol * np.linalg.norm(g)
    assert np.linalg.norm(H - Hf) <= htol * np.linalg.norm(H)
    # convex: the partial minimum of a jointly convex problem
    assert np.linalg.eigvalsh(H)[0] > 0
    return pt
