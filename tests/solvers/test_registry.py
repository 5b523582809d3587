"""The method table and the solve contract: options validated first, failures as statuses."""

from __future__ import annotations

import numpy as np
import pytest

import lmi_sof
from lmi_sof.errors import OptionError, UnknownMethodError
from lmi_sof.solvers import registry
from lmi_sof.solvers.registry import CAPABILITIES, FAMILIES, MethodInfo, OptionInfo

TABLE = ["newton", "anderson-moore", "levine-athans", "bfgs", "trust-exact", "ilmi", "ilmi-vk"]


def _bad_values(opt: OptionInfo) -> list:
    """Values the schema of ``opt`` must reject."""
    if opt.kind == "int":
        bad = [2.5, "10", True, None, np.nan]
        if opt.low is not None:
            bad.append(int(opt.low) - 1)
        return bad
    if opt.kind == "float":
        bad = [np.nan, np.inf, "1e-3", True]
        if opt.low is not None:
            bad.append(opt.low - 5.0)
        if not opt.nullable:
            bad.append(None)
        return bad
    if opt.kind == "bool":
        return [2, "yes", None]
    if opt.kind == "str":
        return ["no-such-choice", 3]
    if opt.kind == "mapping":
        return [[("a", 1)], "x"]
    return []


def test_table_lists_every_method_with_options_and_capabilities():
    info = lmi_sof.method_info()
    assert set(TABLE) <= set(info)
    for name, row in info.items():
        assert row.name == name and row.family in FAMILIES and row.summary
        assert set(row.capabilities) <= CAPABILITIES
        for key, opt in row.options.items():
            assert opt.name == key and opt.doc
            assert opt.check(opt.default, method=name) == opt.default  # defaults are valid
    assert "certified_bound" in info["ilmi"].capabilities
    assert "needs_sdp_solver" not in info["newton"].capabilities
    assert lmi_sof.method_info("newton").options["maxiter"].default == 100
    with pytest.raises(UnknownMethodError):
        lmi_sof.method_info("no-such-method")


@pytest.mark.parametrize("name", TABLE)
def test_every_method_rejects_bad_options_before_running(name, monkeypatch):
    row = lmi_sof.method_info(name)
    # the method must never be called with a bad option: make any call fail loudly
    monkeypatch.setattr(MethodInfo, "func", property(lambda self: pytest.fail("called")))
    prob = lmi_sof.models.helicopter("lq")
    with pytest.raises(OptionError) as exc:
        lmi_sof.solve(prob, name, no_such_option=1)
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, TypeError)
    assert "no_such_option" in str(exc.value)
    for key, opt in row.options.items():
        for bad in _bad_values(opt):
            with pytest.raises(OptionError) as exc:
                lmi_sof.solve(prob, name, **{key: bad})
            msg = str(exc.value)
            assert repr(key) in msg and "must be" in msg and "found" in msg, msg


@pytest.mark.parametrize("kw", [{"maxiter": -1}, {"maxiter": 2.5}, {"maxiter": "10"},
                                {"tol": float("nan")}, {"time_limit": -5}])
def test_issue_reproductions_are_named_errors(kw):
    for method in ("newton", "bfgs", "anderson-moore", "levine-athans", "trust-exact"):
        with pytest.raises(OptionError, match=next(iter(kw))):
            lmi_sof.solve(lmi_sof.models.helicopter("lq"), method, **kw)


def test_check_options_fills_defaults_and_normalises():
    row = lmi_sof.method_info("ilmi")
    out = row.check_options({"solver": "clarabel", "time_limit": 3, "max_sdp": np.int64(5)})
    assert out["solver"] == "CLARABEL" and out["time_limit"] == 3.0 and out["max_sdp"] == 5
    assert isinstance(out["max_sdp"], int)
    assert out["patience"] == row.options["patience"].default


def _add(monkeypatch, name, func, options=()):
    row = MethodInfo(name, "tests:none", "baseline", "test method",
                     {o.name: o for o in options}, frozenset(), func)
    monkeypatch.setitem(registry.METHODS, name, row)


@pytest.mark.parametrize("exc", [TypeError("bad arg inside"), RuntimeError("boom"),
                                 np.linalg.LinAlgError("singular")])
def test_any_exception_inside_a_method_is_a_solver_error_status(monkeypatch, exc):
    def broken(problem, G0=None, *, frame):
        frame.record(phase="main", iteration=0, J=1.0)
        raise exc

    _add(monkeypatch, "broken", broken)
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "broken")
    assert res.status == "solver_error" and not res.success
    assert type(exc).__name__ in res.message
    assert "Traceback" in res.info["traceback"] and "broken" in res.info["traceback"]
    assert len(res.history) == 1  # what was recorded before the failure is kept


def test_unsupported_problem_error_is_a_status(monkeypatch):
    def picky(problem, G0=None, *, frame):
        raise lmi_sof.errors.UnsupportedProblemError("not this one")

    _add(monkeypatch, "picky", picky)
    res = lmi_sof.solve(lmi_sof.models.helicopter("lq"), "picky")
    assert res.status == "unsupported" and "not this one" in res.message


def test_method_gets_validated_options_and_the_frame(monkeypatch):
    seen = {}

    def spy(problem, G0=None, *, frame, k):
        seen.update(k=k, frame=frame)
        return frame.finish(G=np.zeros(problem.gain_shape), status="max_iterations",
                            message="spy", nit=0)

    _add(monkeypatch, "spy", spy, [OptionInfo("k", 3, "int", "an int", low=0),
                                   registry.TIME_LIMIT])
    prob = lmi_sof.SOFProblem.lq(-np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(2),
                                 np.eye(1), np.eye(2))
    res = lmi_sof.solve(prob, "spy", time_limit=7)
    assert seen["k"] == 3  # the default, filled in
    assert seen["frame"].time_limit == 7.0  # time_limit goes to the frame, not the method
    assert res.status == "max_iterations" and np.isfinite(res.J)


def test_register_compatibility_path(monkeypatch):
    monkeypatch.setattr(registry, "METHODS", dict(registry.METHODS))
    import lmi_sof.solvers as solvers

    monkeypatch.setattr(solvers, "METHODS", registry.METHODS)

    @solvers.register("legacy-test")
    def legacy(problem, G0=None, *, maxiter: int = 4, **options):
        prob_G = np.zeros(problem.gain_shape)
        from lmi_sof.result import make_result

        return make_result(problem=problem, method="legacy-test", G=prob_G,
                           J=lmi_sof.cost(problem, prob_G), status="max_iterations",
                           message=f"maxiter={maxiter}, {sorted(options)}", nit=0, history=[],
                           time=0.0)

    prob = lmi_sof.SOFProblem.lq(-np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(2),
                                 np.eye(1), np.eye(2))
    res = lmi_sof.solve(prob, "legacy-test", maxiter=2, extra=1)
    assert res.message.startswith("maxiter=2, ['extra']")
    assert "legacy-test" in lmi_sof.method_info()
