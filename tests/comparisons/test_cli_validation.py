"""Every argument is checked before anything runs or is written: one-line errors, exit 2."""

import subprocess
import sys

import pytest

from comparisons.cli import main
from comparisons.store import Store
from comparisons.sweep import SweepConfig, plan, run_sweep

_BASE = ["--cases", "HE1-lq", "--methods", "newton", "--starts", "0"]


def _error(capsys, argv):
    """Run the CLI in-process; return (exit status, stderr)."""
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(argv))
    return exc.value.code, capsys.readouterr().err


@pytest.mark.parametrize("args, needle", [
    (["--methods", "newtonn"], "unknown method 'newtonn' (did you mean 'newton'?)"),
    (["--methods", "ilmi[foo=1]"], "foo"),
    (["--methods", "newton[maxiter=abc]"], "maxiter"),
    (["--methods", "newton[max_n=-2]"], "max_n"),
    (["--methods", "newton[tol"], "malformed"),
    (["--cases", "HE1-lqq"], "unknown case 'HE1-lqq'"),
    (["--cases", "rand[n=4,sed=7]"], "unknown parameter 'sed' (did you mean 'seed'?)"),
    (["--cases", "aircraft[foo=1]"], "unknown parameter 'foo'"),
    (["--cases", "crm[bar=1]"], "unknown parameter 'bar'"),
    (["--starts", "-1"], "--starts"),
    (["--starts", "3-1"], "empty"),
    (["--starts", "a"], "--starts"),
    (["--timeout", "nan"], "--timeout"),
    (["--timeout", "-5"], "--timeout"),
    (["--timeout", "0"], "--timeout"),
    (["--jobs", "0"], "--jobs"),
    (["--retry", "timout"], "unknown status 'timout'"),
    (["--scheduler", "not an address"], "not an address"),
])
def test_bad_arguments_are_one_line_errors_and_write_nothing(tmp_path, capsys, args, needle):
    argv = ["run", *_BASE, *args, "--out", str(tmp_path / "out"), "--table", "t"]
    code, err = _error(capsys, argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and needle in lines[0], err
    assert not (tmp_path / "out").exists()


def test_scheduler_without_dask_gives_the_install_hint(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if missing
    code, err = _error(capsys, ["run", *_BASE, "--scheduler", "tcp://127.0.0.1:8786",
                                "--out", str(tmp_path / "out")])
    assert code == 2 and "pip install '.[dask]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_typo_in_method_exits_2_and_writes_nothing_subprocess(tmp_path):
    out = subprocess.run([sys.executable, "-m", "comparisons", "run", "--cases", "HE1-lq",
                          "--methods", "newtonn", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "newtonn" in out.stderr
    assert out.stdout == "" and not (tmp_path / "o").exists()


def test_report_on_missing_folder_is_an_error(tmp_path, capsys):
    code, err = _error(capsys, ["report", "--out", str(tmp_path / "resluts")])
    assert code == 2 and "no such directory" in err
    assert not (tmp_path / "resluts").exists()


def test_list_into_a_closed_pipe_is_quiet():
    proc = subprocess.run(f"{sys.executable} -m comparisons list | head -n 2", shell=True,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert "BrokenPipeError" not in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stdout.splitlines()) == 2


def test_run_without_table_writes_a_scratch_table(capsys):
    assert main(["run", *_BASE, "--dry-run"]) == 0
    assert "results/local/scratch" in capsys.readouterr().out
    assert main(["run", "--preset", "sweep", "--cases", "HE1-lq", "--dry-run"]) == 0
    assert "-> results/sweep" in capsys.readouterr().out


def test_resume_key_includes_budget_and_machine(tmp_path):
    cfg = SweepConfig(cases=["HE1-lq"], methods=["newton"], starts=[0], timeout=5.0,
                      out=str(tmp_path), table="t", code="test")
    run_sweep(cfg, quiet=True)
    st = Store(tmp_path / "t")
    assert plan(cfg, st)[2] == 1  # same budget, same machine: stored
    cfg.timeout = 30.0
    tasks, _, already = plan(cfg, st)
    assert already == 0 and len(tasks) == 1  # another budget: run again
    cfg.timeout = 5.0
    tasks, _, already = plan(cfg, st, machine="another-machine")
    assert already == 0 and len(tasks) == 1


def test_main_computes_and_prints_the_headline(tmp_path, capsys):
    argv = ["main", "--cases", "HE1-lq", "--methods", "newton,bfgs", "--starts", "0",
            "--out", str(tmp_path), "--code-version", "test"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "[main] 2 to run" in out and "computed 2 runs" in out
    assert "[main] 2/2 runs" in out  # progress lines also when not on a terminal
    assert "Headline" in out and "HE1-lq" in out and "bfgs" in out
    assert f"report written: {tmp_path / 'README.md'}" in out
    # every row records the code version it ran with (the files as they are)
    from comparisons.provenance import code_version

    runs = Store(tmp_path / "main").load_runs()
    assert set(runs["code"]) == {code_version().digest}
    # and the cost of every returned gain evaluated independently (judge: reproduced)
    assert ((runs["J_indep"] - runs["J_check"]).abs() <= 1e-10 * runs["J_check"]).all()
    assert main(argv) == 0  # a second main resumes: nothing computed
    assert "computed 0 runs" in capsys.readouterr().out


def test_main_publish_writes_the_reference_table(tmp_path, capsys, monkeypatch):
    import comparisons.cli as cli

    monkeypatch.setattr(cli, "RESULTS", str(tmp_path / "ref"))
    monkeypatch.setattr(cli, "LOCAL", str(tmp_path / "local"))
    argv = ["--cases", "HE1-lq", "--methods", "newton", "--starts", "0", "--code-version", "t",
            "--quiet"]
    assert main(["main", *argv]) == 0  # the user's run: local table and local report
    assert (tmp_path / "local" / "main" / "runs.csv").exists()
    assert "your run" in (tmp_path / "local" / "README.md").read_text()
    assert not (tmp_path / "ref").exists()
    assert main(["main", "--publish", *argv]) == 0  # the maintainers' reference
    assert (tmp_path / "ref" / "main" / "runs.csv").exists()
    assert "this is the reference" in (tmp_path / "ref" / "README.md").read_text()
    assert main(["run", "--preset", "sweep", *argv]) == 0
    assert (tmp_path / "ref" / "sweep" / "runs.csv").exists()
    assert main(["run", *argv]) == 0
    assert (tmp_path / "local" / "scratch" / "runs.csv").exists()


def test_prune_keeps_exactly_the_configuration(tmp_path):
    cfg = SweepConfig(cases=["HE1-lq"], methods=["newton", "bfgs"], starts=[0], timeout=5.0,
                      out=str(tmp_path), table="t", code="test")
    run_sweep(cfg, quiet=True)
    st = Store(tmp_path / "t")
    assert sorted(st.load_runs()["method"]) == ["bfgs", "newton"]
    cfg.methods, cfg.prune = ["newton"], True
    assert run_sweep(cfg, quiet=True).computed == 0  # newton resumed, bfgs pruned
    runs, traces = st.load_runs(), st.load_traces()
    assert list(runs["method"]) == ["newton"] and set(traces["key"]) == set(runs["key"])


def test_main_offers_no_preset_it_refuses(capsys):
    with pytest.raises(SystemExit):
        main(["main", "--help"])
    text = capsys.readouterr().out
    assert "--preset" not in text and "'sweep'" not in text
    assert "(default: 75)" in text  # the main preset's own budget, stated
    code, err = _error(capsys, ["main", "--preset", "sweep"])
    assert code == 2 and "main runs the 'main' preset and takes no --preset" in err
    assert "'python -m comparisons run --preset NAME'" in err and "heavy" in err
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "--preset {heavy,main,sweep,weights}" in capsys.readouterr().out


def test_run_into_a_closed_pipe_stores_its_rows_and_says_so(tmp_path):
    """``run ... | head``: the runs under way finish and are stored, no new one starts,
    exit status 141 (not 0) and a line on stderr; the same command resumes the rest."""
    cmd = [sys.executable, "-m", "comparisons", "run", "--cases",
           "HE1-lq,rand[n=3,m=1,p=1,seed=1]", "--methods", "newton,bfgs", "--starts", "0-3",
           "--out", str(tmp_path), "--table", "t", "--verbose", "--code-version", "test"]
    head = subprocess.Popen(["head", "-n", "1"], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL)
    proc = subprocess.run(cmd, stdout=head.stdin, stderr=subprocess.PIPE, text=True,
                          timeout=300)
    head.stdin.close()
    head.wait(timeout=60)
    assert proc.returncode == 141, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr
    line = [ln for ln in proc.stderr.splitlines() if "standard output was closed" in ln]
    assert len(line) == 1, proc.stderr
    stored = Store(tmp_path / "t").load_runs()
    assert f"; {len(stored)} finished runs are stored in" in line[0]
    assert not len(stored) or stored["status"].eq("converged").all()
    # nothing lost: the same command (output kept this time) runs exactly the rest
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{16 - len(stored)} to run" in again.stdout
    assert len(Store(tmp_path / "t").load_runs()) == 16
