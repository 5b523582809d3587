"""Method labels, case registry, start gains."""

import numpy as np
import pytest

from comparisons.cases import CaseUnavailable, build, case_hash, expand_cases, parse_case
from comparisons.methods import parse_method, parse_methods
from comparisons.starts import gain_hash, make_start


def test_method_label_canonical_and_typed():
    spec = parse_method("ilmi[max_sdp=200, tol=1e-6,max_n=20]")
    assert spec.name == "ilmi"
    assert spec.options == {"max_sdp": 200, "tol": 1e-6, "max_n": 20}
    assert spec.label == "ilmi[max_n=20,max_sdp=200,tol=1e-06]"
    assert spec.solve_options == {"max_sdp": 200, "tol": 1e-6}
    assert parse_method(spec.label).label == spec.label
    assert spec.skip_reason(21, 1, 1).startswith("size cap")
    assert spec.skip_reason(20, 1, 1) is None
    with pytest.raises(ValueError):
        parse_method("ilmi[max_sdp]")


def test_method_groups_and_lists():
    labels = [s.label for s in parse_methods(["newton,ilmi[max_sdp=5]", "newton", "sweep"])]
    assert labels[:2] == ["newton", "ilmi[max_sdp=5]"]
    assert len(labels) == len(set(labels))
    assert "anderson-moore" in labels


def test_cases_expand_and_skip_reasons():
    names = [c.name for c in expand_cases("he1,AC5,rand[n=3,m=1,p=1,seed=2]")]
    assert names == ["HE1-lq", "HE1-h2", "AC5", "rand[n=3,m=1,p=1,seed=2]"]
    assert len(expand_cases("compleib")) == 62
    with pytest.raises(CaseUnavailable, match="discrete"):
        build(parse_case("REA4"))
    with pytest.raises(ValueError):
        parse_case("NOPE9")


def test_case_hash_tracks_data():
    a = build(parse_case("HE1-lq"))
    assert case_hash(a) == case_hash(build(parse_case("HE1-lq")))
    assert case_hash(a) != case_hash(build(parse_case("HE1-h2")))


def test_start_gain_common_stable_deterministic():
    prob = build(parse_case("HE1-lq"))
    s1 = make_start(prob, "HE1-lq", 1, seed=0)
    s1b = make_start(prob, "HE1-lq", 1, seed=0)
    s2 = make_start(prob, "HE1-lq", 2, seed=0)
    assert s1.ok and s1.hash == s1b.hash == gain_hash(s1.G0)
    assert s1.hash != s2.hash
    assert np.max(np.linalg.eigvals(prob.closed_loop_matrix(s1.G0)).real) < 0
    assert make_start(prob, "HE1-lq", 0, seed=0).G0 is None


def test_aircraft_case_is_lazy(monkeypatch):
    import lmi_sof

    def missing(**kw):
        raise ImportError("no aircraft yet")

    monkeypatch.setattr(lmi_sof.models, "aircraft", missing)
    with pytest.raises(CaseUnavailable, match="unavailable"):
        build(parse_case("aircraft"))
    he1 = lmi_sof.models.helicopter("lq")
    seen = {}

    class Model:  # what aircraft() returns: a model whose sof_problem() is the case
        def __init__(self, **kw):
            seen.update(kw)

        def sof_problem(self, name):
            return he1

    monkeypatch.setattr(lmi_sof.models, "aircraft", Model)
    assert build(parse_case("aircraft[mach=0.7]")) is he1
    assert seen == {"mach": 0.7}
