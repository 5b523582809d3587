"""The order study's closed-loop tools (comparisons/gla/fixed_order.py) against the SOF ones."""

from __future__ import annotations

import importlib
from types import SimpleNamespace

import control
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import lmi_sof
from comparisons.gla import fixed_order
from comparisons.gla.fixed_order import (
    NOISE_FLOOR,
    compensated_system,
    compensator_margins,
    controller_like,
    gla_rows,
    h2_check,
    lqg_compensator,
)
from lmi_sof.augment import augment, compensated_loop, controller, realize
from lmi_sof.gla.evaluate import evaluate
from lmi_sof.gla.gusts import CRM_MASS, discrete_gust_set, one_minus_cosine
from lmi_sof.gla.margins import margins
from lmi_sof.gla.posing import gla_problem
from lmi_sof.gla.sensors import Sensor, SensorSet, append_sensors
from lmi_sof.gla.system import Channel, FlightPoint, GLASystem, Limits
from lmi_sof.gla.turbulence import von_karman_filter

#: a stabilising GLA gain of the regional aircraft (tests/gla/test_gla_margins.py)
G_REGIONAL = np.array([[3.34e-05, 6.34e-04, 2.74e-03, -3.98e-01],
                       [-2.32e-05, -3.01e-04, -1.35e-03, -3.05e-01]])


@pytest.fixture(scope="module")
def regional():
    model = lmi_sof.models.aircraft()
    return model.gla_system("wing_cg_accel_q"), model.gla_problem(rho=0.341)


def test_static_gain_with_idle_compensator_states_evaluates_as_the_sof_gain(regional):
    """Two appended states that no measurement drives: the same gust peaks and RMS, to the
    accuracy of evaluate() on this badly scaled model (its unbalanced Lyapunov solves and
    matrix exponentials round differently for the larger loop: 1.3e-5 relative on the surface
    rates, open loop included)."""
    system, prob = regional
    pk = augment(prob, 2)
    comp = controller(pk, realize(pk, G_REGIONAL))
    assert comp.order == 2
    sys_k, Gk = compensated_system(system, comp)
    gusts = discrete_gust_set(altitude=system.flight.altitude, mass=system.mass,
                              H=np.array([30.0, 107.0]))
    ev0 = evaluate(system, G_REGIONAL, gusts=gusts)
    evk = evaluate(sys_k, Gk, gusts=gusts)
    assert evk.stable
    np.testing.assert_allclose(evk.peaks["closed"], ev0.peaks["closed"], rtol=1e-4)
    np.testing.assert_allclose(evk.rms["closed"], ev0.rms["closed"], rtol=1e-4)
    np.testing.assert_allclose(evk.peaks["open"], ev0.peaks["open"], rtol=1e-4)


def test_compensator_margins_of_a_static_gain_are_the_sof_margins(regional):
    system, _ = regional
    comp = controller_like((np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((2, 0)), G_REGIONAL),
                           lmi_sof.models.aircraft().gla_problem(rho=0.341))
    mine, theirs = compensator_margins(system, comp).summary(), margins(system,
                                                                        G_REGIONAL).summary()
    for key in ("GM_min_dB", "PM_min_deg", "disk_alpha_in", "disk_alpha_out",
                "delay_margin_ms"):
        assert mine[key] == pytest.approx(theirs[key], rel=1e-9), key


def test_compensator_loops_close_to_the_compensated_system(regional):
    """The loop K P broken at the actuators (margins) and the system with the compensator's
    states appended (evaluate) close to the same poles: two independent constructions."""
    system, prob = regional
    pk = augment(prob, 1)
    rng = np.random.default_rng(0)
    th = pk.parametrization.params(realize(pk, G_REGIONAL))
    G = pk.parametrization.gain(th + 1e-2 * np.abs(th).max() * rng.standard_normal(th.size))
    comp = controller(pk, G)
    assert np.abs(comp.Bc).max() > 0
    rep = compensator_margins(system, comp)
    sys_k, Gk = compensated_system(system, comp)
    lam_sys = np.linalg.eigvals(sys_k.gust.closed_loop(Gk)[0])
    ch = system.gust
    Li_A = np.block([[ch.A, np.zeros((ch.A.shape[0], 1))], [comp.Bc @ ch.Cy, comp.Ac]])
    Li_B = np.vstack([ch.Bu, comp.Bc @ ch.Dyu])
    Li_C = np.hstack([comp.Dc @ ch.Cy, comp.Cc])
    M = np.eye(ch.Bu.shape[1]) + comp.Dc @ ch.Dyu
    lam_loop = np.linalg.eigvals(Li_A - Li_B @ np.linalg.solve(M, Li_C))
    cost = np.abs(lam_sys[:, None] - lam_loop[None, :])
    r, c = linear_sum_assignment(cost)
    scale = np.abs(lam_loop).max()
    assert cost[r, c].max() <= 1e-8 * scale
    assert rep.abscissa == pytest.approx(lam_loop.real.max(), rel=1e-8)


def test_h2_check_is_accurate_on_the_badly_scaled_aircraft(regional):
    """The independent evaluation balances the loop first (unbalanced: 3e-6 off here)."""
    _, prob = regional
    comp = controller_like((np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((2, 0)), G_REGIONAL),
                           prob)
    assert h2_check(prob, comp) == pytest.approx(lmi_sof.cost(prob, G_REGIONAL), rel=1e-10)


def test_h2_check_and_the_lqg_reference():
    he = lmi_sof.models.helicopter("h2")
    r0 = lmi_sof.solve(he, "newton")
    pk = augment(he, 2)
    res = lmi_sof.solve(pk, "newton", G0=realize(pk, r0.G))
    assert h2_check(he, controller(pk, res.G)) == pytest.approx(res.J, rel=1e-9)
    nu = np.array([1e-2])
    mats, floor, J_floor = lqg_compensator(he, nu)
    assert h2_check(floor, mats) == pytest.approx(J_floor, rel=1e-8)   # it is the LQG loop
    J_true = h2_check(he, mats)
    assert J_true <= J_floor                                           # the floor costs
    assert np.isfinite(J_true) and compensated_loop(he, mats).nstates == 2 * he.n


#: the toy aircraft's in-plane mode: 5 Hz at 0.4 % damping, neither excited, driven nor seen
W_IN, ZETA_IN = 2 * np.pi * 5.0, 0.004


def _toy_aircraft() -> GLASystem:
    """A 3 Hz wing mode driven by a first-order surface and the gust, a strain-gauge load
    sensor, and an in-plane mode no loop moves (the regional aircraft has such modes): the
    least-damped mode of every closed loop, which the moved modes' damping leaves out."""
    V, w0, z0, wa = 200.0, 2 * np.pi * 3.0, 0.05, 2 * np.pi * 10.0
    Z = np.zeros
    A = Z((5, 5))              # q, q', delta, in-plane a, a'
    A[0, 1] = 1.0
    A[1, :3] = [-w0 ** 2, -2 * z0 * w0, -300.0]
    A[2, 2] = -wa
    A[3:, 3:] = [[0, 1], [-W_IN ** 2, -2 * ZETA_IN * W_IN]]
    Bu, Bg = Z((5, 1)), Z((5, 1))
    Bu[2, 0], Bg[1, 0] = wa, 5.0
    C = np.vstack([[1e4, 0, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, -wa, 0, 0], A[1]])
    Du, Dg = np.array([[0.0], [0], [wa], [0]]), np.array([[0.0], [0], [0], [5.0]])
    names = ("load", "delta", "delta_rate", "acc")
    gust = Channel(A=A, Bu=Bu, Bw=Bg, C=C, Du=Du, Dw=Dg, Cy=Z((0, 5)), Dyu=Z((0, 1)),
                   Dyw=Z((0, 1)), output_names=names, measurement_names=(), input_names=("w",))
    f = von_karman_filter(sigma=1.0, velocity=V)
    turb = Channel(A=np.block([[A, Bg @ f.C[:1]], [Z((f.n, 5)), f.A]]),
                   Bu=np.vstack([Bu, Z((f.n, 1))]), Bw=np.vstack([Z((5, 1)), f.B]),
                   C=np.hstack([C, Dg @ f.C[:1]]), Du=Du, Dw=Z((4, 1)), Cy=Z((0, 5 + f.n)),
                   Dyu=Z((0, 1)), Dyw=Z((0, 1)), output_names=names, measurement_names=(),
                   input_names=("turbulence",))
    sensors = SensorSet("load", (Sensor("load", noise_rms=0.01),), "one strain gauge")

    def signal(t, gust_length, amplitude):
        return one_minus_cosine(t, gust_length=gust_length, velocity=V,
                                amplitude=amplitude)[0][:, None]

    return GLASystem(name="toy", flight=FlightPoint(0.6, V, 0.6, 7000.0),
                     gust=append_sensors(gust, sensors, with_noise=False),
                     turbulence=append_sensors(turb, sensors, with_noise=True),
                     gust_signal=signal, loads=("load",), comfort=("acc",),
                     limits=Limits(deflection={"delta": 0.2}, rate={"delta_rate": 2.0},
                                   unit="rad"),
                     sensor_set="load", mass=CRM_MASS, meta={"sensors": sensors},
                     references={"load": 100.0})


def _gain_margin_db(gms) -> float:
    """The smaller of the upward and downward gain margins (dB) from python-control's gains."""
    up = min((g for g in gms if g > 1), default=np.inf)
    down = max((g for g in gms if g < 1), default=0.0)
    with np.errstate(divide="ignore"):
        return min(20 * np.log10(up), -20 * np.log10(down))


def test_gla_rows_take_the_margins_of_k_p_and_the_moved_modes_damping(monkeypatch):
    """The GLA rows of the order study on a toy aircraft: evaluate() never computes its own
    margins of the compensated system (every compensator state a sensor channel: 13 GB at
    the CRM's full order), the margins are those of the loop K P broken at the surface (P K
    at the sensor: the same loop here, one of each), and the damping is that of the modes the
    compensator moves, not of the in-plane mode it cannot: checked against python-control's
    loop and the eigenvalues of its closed loop."""
    system = _toy_aircraft()
    ac = SimpleNamespace(key="toy", problem=gla_problem(system, rho=1.0), system=system,
                         wrbm="load", nu=NOISE_FLOOR * np.array(
                             [s.noise_intensity for s in system.meta["sensors"].sensors]))
    comps = []

    def recorded(system_, comp):      # the designs, in the rows' order
        comps.append(comp)
        return compensated_system(system_, comp)

    def refused(*args, **kwargs):
        raise AssertionError("evaluate() computed the margins of the compensated system")

    monkeypatch.setattr(fixed_order, "compensated_system", recorded)
    # the module, not the function lmi_sof.gla re-exports under its name
    monkeypatch.setattr(importlib.import_module("lmi_sof.gla.evaluate"), "loop_margins", refused)
    rows, _ = gla_rows(ac, (0, 1), newton_limit=60.0)
    ch = system.gust
    assert [r["order"] for r in rows] == [0, 1, ac.problem.n] and len(comps) == 3
    plant = control.ss(ch.A, ch.Bu, ch.Cy, ch.Dyu)
    fixed = np.linalg.eigvals(ch.A[3:5, 3:5])
    for row, comp in zip(rows, comps, strict=True):
        K = comp.statespace
        gms, pms = control.stability_margins(K * plant, returnall=True)[:2]
        assert row["GM_min_dB"] == pytest.approx(_gain_margin_db(gms), rel=1e-6), row["design"]
        pm = min(np.abs((np.asarray(pms) + 180.0) % 360.0 - 180.0), default=np.inf)
        assert row["PM_min_deg"] == pytest.approx(pm, rel=1e-6), row["design"]
        lam = np.linalg.eigvals(control.feedback(plant, K).A)     # u = -K y
        # every copy of the in-plane pair: the plant's (exactly), and in the full-order LQG
        # its estimator's, which the one-to-one pairing matched to a compensator state
        # (compensated_system starts those at -1) and called moved
        for mu in fixed:
            i = np.argmin(np.abs(lam - mu))
            assert abs(lam[i] - mu) <= 1e-9 * abs(mu)
            lam = lam[np.abs(lam - mu) > 1e-5 * abs(mu)]
        osc = lam[lam.imag != 0]
        zeta = float(np.min(-osc.real / np.abs(osc)))
        assert row["moved_min_damping"] == pytest.approx(zeta, rel=1e-6), row["design"]
    # the designs move the wing mode: the in-plane damping would be no check at all
    assert min(r["moved_min_damping"] for r in rows) > 2 * ZETA_IN
