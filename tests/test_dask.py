"""``validate --scheduler``: the same tasks on a dask.distributed cluster, the same results."""

import json
import sys
from contextlib import closing

import pytest

from cases.store import open_store
from cli.main import main

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")

# the fastest smoke runs: one matrix run, and one with a two-resolution convergence study
CASES = ["hydrostatic-tank", "couette"]


def validate(tmp_path, name, *extra):
    runs, history = tmp_path / name / "runs", tmp_path / name / "h.sqlite"
    argv = ["validate", "--cases", *CASES, "--tier", "smoke", "--runs", str(runs)]
    argv += ["--history", str(history), "--quiet", "--no-stability", "--no-report", *extra]
    assert main(argv) == 0
    results = {
        str(p.relative_to(runs)): json.loads(p.read_text()) for p in runs.rglob("result.json")
    }
    with closing(open_store(history)) as conn:
        rows = conn.execute("SELECT result_json FROM runs").fetchall()
    # a set: the couette matrix run and its dx = 0.01 convergence run have the same inputs,
    # one row or two depending on whether they started in the same second
    recorded = {
        (r["case"], r["dx"], r["variant"], json.dumps(r["metrics"], sort_keys=True))
        for r in (json.loads(row[0]) for row in rows)
    }
    return results, recorded


def test_validate_on_a_dask_cluster_equals_a_local_run(tmp_path, capsys):
    local, local_store = validate(tmp_path, "local", "--jobs", "1")
    # An in-process cluster (processes=False): it starts in about a second and its worker
    # thread already has the compiled kernels, where a worker process would import and load
    # the numba cache first; the tasks still go through the scheduler and the client exactly
    # as on a remote cluster. One worker thread: one run at a time, as a worker should run.
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote, remote_store = validate(tmp_path, "dask", "--scheduler", cluster.scheduler_address)
    out = capsys.readouterr().out
    assert f"on the Dask cluster at {cluster.scheduler_address}" in out
    assert "observed order" in out  # the convergence study found the runs the workers wrote
    assert sorted(local) == sorted(remote) and len(local) == 4
    for key, res in local.items():
        # same inputs, same solver, same thread count: the same numbers
        for field in ("input_hash", "status", "n_steps", "metrics"):
            assert remote[key][field] == res[field], (key, field)
    # recorded by the client, as a local validate records them
    assert len(local_store) == 3 and remote_store == local_store


def test_scheduler_that_does_not_answer_is_a_clear_error(tmp_path, capsys):
    argv = ["validate", "--cases", "hydrostatic-tank", "--tier", "smoke", "--no-stability"]
    argv += ["--runs", str(tmp_path), "--no-report", "--scheduler", "tcp://127.0.0.1:9"]
    # port 9 (discard) has no listener; a second, not the default 30 s, to give up
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(argv) == 2
    assert "--scheduler 'tcp://127.0.0.1:9': no Dask scheduler answers" in capsys.readouterr().err


def test_scheduler_without_distributed_installed_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    argv = ["validate", "--cases", "hydrostatic-tank", "--tier", "smoke", "--no-stability"]
    argv += ["--runs", str(tmp_path), "--no-report", "--scheduler", "tcp://127.0.0.1:8786"]
    assert main(argv) == 2
    assert "--scheduler needs dask.distributed, which is not installed" in capsys.readouterr().err
