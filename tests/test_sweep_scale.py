"""Sweeps at scale: batched chunks bitwise equal to one run per task, faults of the machinery kept
apart from run failures, nothing lost on interruption, one sweep per folder, a real Dask cluster."""

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import CancelledError, Future, ThreadPoolExecutor

import numpy as np
import pytest

from ftsmc import ParameterError, Result, Scenario
from ftsmc.sweep import Grid, SweepLockedError, _lock, sweep

BASE = Scenario(q0=(2.0, 0.5), T=0.2, dt=1e-3, name="s", noise_std=(1e-4, 1e-3))
GRID = Grid(BASE, {"params.alpha2": [2.0, 8.0], "q0": [[2.0, 0.5], [1.0, 1.0], [6.0, 5.0]], "seed": [0, 1]})
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _logged(log):
    """The run records of a sweep's log (its header lines name the ftsmc version)."""
    return [r for r in map(json.loads, log.read_text().splitlines()) if "run_id" in r]


def _rows(table):
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in table.rows]


def test_chunks_equal_one_run_per_task(tmp_path):
    one = sweep(GRID, tmp_path / "one", workers=1, progress=False, chunk_size=1, save_runs=True)
    many = sweep(GRID, tmp_path / "many", workers=2, progress=False, chunk_size=5, save_runs=True)
    assert len(one) == 12 and _rows(one) == _rows(many)
    assert 0 < len(one.failed()) < 12  # q0 = [6, 5] diverges at this step, the others run
    for row in (r for r in one.rows if r["status"] == "ok"):
        a = Result.load(tmp_path / "one" / "runs" / f"{row['run_id']}.npz")
        b = Result.load(tmp_path / "many" / "runs" / f"{row['run_id']}.npz")
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.tau, b.tau)
        assert a.meta["scenario"] == b.meta["scenario"]
    # a chunk with a run that cannot be built: each run says what is wrong with it
    bad = [BASE.replace(q0=(2.0, 0.5)), BASE.replace(q0=(1.0, 1.0), params={"alpha2": 2.0})]
    t = sweep(bad + [BASE.replace(q0=(60.0, 50.0), dt=1e-2, T=0.5, noise_std=None)], None, workers=1, progress=False)
    assert [r["status"] for r in t.rows] == ["ok", "ok", "failed"] and "diverged" in t.rows[2]["error"]


def test_a_cut_last_line_is_repaired_and_the_folder_locked(tmp_path):
    small = Grid(BASE, {"params.alpha2": [2.0, 4.0, 8.0]})
    sweep(small, tmp_path, workers=1, progress=False)
    log = tmp_path / "results.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:3]) + "\n" + lines[3][: len(lines[3]) // 2])  # the last record cut
    t = sweep(small, tmp_path, workers=1, progress=False)
    rows = [json.loads(x) for x in log.read_text().splitlines()]  # every line parses again
    assert len(rows) == 4 and "ftsmc_version" in rows[0] and len(t) == 3 and t.unfinished == 0
    held = _lock(tmp_path)
    try:
        with pytest.raises(SweepLockedError, match=rf"another sweep \(pid {os.getpid()}\) is writing into"):
            sweep(small, tmp_path, workers=1, progress=False)
    finally:
        held.close()
    with pytest.raises(ParameterError, match="error_tol must be a number > 0 \\[rad\\]; got 'x'"):
        sweep(small, tmp_path, error_tol="x")


class _Flaky(ThreadPoolExecutor):
    """An executor whose first ``n`` futures are lost (cancelled), as a dying cluster's are."""

    def __init__(self, n):
        super().__init__(1)
        self.left = n

    def submit(self, fn, *args, **kw):
        if self.left > 0:
            self.left -= 1
            f = Future()
            f.set_exception(CancelledError())
            return f
        return super().submit(fn, *args, **kw)


def test_faults_of_the_machinery_are_not_run_failures(tmp_path):
    small = Grid(BASE, {"params.alpha2": [2.0, 4.0, 8.0, 16.0]})
    with _Flaky(1) as ex:  # one chunk lost, resubmitted once: everything runs
        t = sweep(small, tmp_path / "a", executor=ex, progress=False, chunk_size=1)
    assert len(t) == 4 and t.unfinished == 0 and not t.failed()
    with _Flaky(2) as ex:  # no retry: the lost runs stay unfinished, never recorded as failed
        t = sweep(small, tmp_path / "b", executor=ex, progress=False, chunk_size=1, retries=0)
    assert len(t) == 2 and t.unfinished == 2 and not t.failed() and "CancelledError" in t.faults[0]
    t = sweep(small, tmp_path / "b", workers=1, progress=False)  # the rerun finishes them, once each
    assert len(t) == 4 and t.unfinished == 0
    assert len(_logged(tmp_path / "b" / "results.jsonl")) == 4


def _cli(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "sweep", *args], capture_output=True, text=True, env=ENV, timeout=timeout
    )


def test_cli_exit_codes_and_cluster_options(tmp_path):
    f = tmp_path / "sw.toml"
    f.write_text('[base]\nT = 0.5\ndt = 0.01\nq0 = [60.0, 50.0]\n[grid]\n"params.alpha2" = [2.0, 4.0]\n')
    p = _cli(str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--no-progress")
    assert p.returncode == 1 and "every run failed; the first: SimulationDivergedError" in p.stderr
    p = _cli(str(f), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1")
    assert p.returncode == 2 and "--workers sets a local process pool" in p.stderr
    p = _cli(str(f), "--scheduler", "nonsense")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "must be an address like tcp://" in p.stderr
    t0 = time.monotonic()
    p = _cli(str(f), "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1")
    assert p.returncode == 2 and "cannot reach the Dask scheduler tcp://127.0.0.1:9 within 1 s" in p.stderr
    assert p.stderr.count("\n") == 1 and time.monotonic() - t0 < 30
    f.write_text('[base]\nT = 0.2\ndt = 0.001\n[grid]\n"params.alpha2" = [2.0]\n[options]\nerror_tol = "x"\n')
    p = _cli(str(f))
    assert p.returncode == 2 and "options.error_tol: expected a number > 0 [rad], got 'x'" in p.stderr


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _slow_sweep_file(tmp_path, n=8, T=2.0):
    f = tmp_path / "slow.toml"
    values = ", ".join(str(2.0 + i) for i in range(n))
    f.write_text(f'[base]\nT = {T}\ndt = 0.0002\n[grid]\n"params.alpha2" = [{values}]\n')
    return f


def test_kill_9_of_the_client_leaves_no_pool_worker(tmp_path):
    f = _slow_sweep_file(tmp_path)
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "sweep",
            str(f),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "2",
            "--chunk-size",
            "1",
            "--no-progress",
        ],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    kids = []
    while time.monotonic() < deadline and len(kids) < 2:
        time.sleep(0.2)
        kids = _children(p.pid)
    assert len(kids) >= 2, "the pool did not start"
    time.sleep(1.0)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)], "pool workers outlived their parent"


def test_sigint_logs_the_runs_that_finished(tmp_path):
    """Every run that wrote its .npz is in the log when the interrupted sweep exits; a rerun redoes none."""
    f = _slow_sweep_file(tmp_path, n=8, T=5.0)  # about 1 s a run: the signal lands mid-sweep
    f.write_text(f.read_text() + "[options]\nsave_runs = true\n")
    out = tmp_path / "o"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "sweep",
            str(f),
            "--out",
            str(out),
            "--workers",
            "2",
            "--chunk-size",
            "1",
            "--no-progress",
        ],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    log = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (log.is_file() and log.read_text().count("\n") >= 2):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    logged = [r["run_id"] for r in _logged(log)]
    assert len(set(logged)) == len(logged) >= 2
    written = {p.stem for p in (out / "runs").glob("*.npz")}
    assert written <= set(logged)  # nothing finished unlogged
    p = _cli(str(f), "--out", str(out), "--workers", "1", "--no-progress")
    assert p.returncode == 0, p.stderr
    again = [r["run_id"] for r in _logged(log)]
    assert len(again) == 8 and len(set(again)) == 8 and again[: len(logged)] == logged


def _dask(*args, log):
    """``dask scheduler|worker …`` through this interpreter (no reliance on a console script on PATH)."""
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=ENV
    )


def _stop(*procs):
    for pr in procs:
        if pr.poll() is None:
            os.killpg(pr.pid, signal.SIGKILL)
            pr.wait(timeout=30)


def test_a_real_cluster_survives_a_killed_worker_and_a_lost_scheduler(tmp_path):
    pytest.importorskip("distributed")
    sched_file = tmp_path / "scheduler.json"
    logf = open(tmp_path / "dask.log", "w")
    f = tmp_path / "sw.toml"
    values = ", ".join(str(2.0 + i) for i in range(24))
    f.write_text(f'[base]\nT = 0.6\ndt = 0.0002\n[grid]\n"params.alpha2" = [{values}]\n')
    procs = []
    try:

        def start_cluster():
            sched_file.unlink(missing_ok=True)
            s = _dask(
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
                log=logf,
            )
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not sched_file.is_file():
                time.sleep(0.2)
            ws = [
                _dask(
                    "worker",
                    "--scheduler-file",
                    str(sched_file),
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    log=logf,
                )
                for _ in range(2)
            ]
            return s, ws

        s, ws = start_cluster()
        procs += [s, *ws]
        out = tmp_path / "o"
        args = [str(f), "--out", str(out), "--scheduler-file", str(sched_file), "--chunk-size", "1", "--no-progress"]
        p = subprocess.Popen(
            [sys.executable, "-m", "ftsmc.cli", "sweep", *args],
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        log = out / "results.jsonl"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (log.is_file() and log.read_text().count("\n") >= 4):
            time.sleep(0.1)
        _stop(ws[0])  # a worker dies mid-sweep
        while time.monotonic() < deadline and not (log.is_file() and log.read_text().count("\n") >= 9):
            time.sleep(0.1)
        _stop(s)  # then the scheduler
        _, err = p.communicate(timeout=180)
        assert p.returncode == 3, err
        assert "unfinished after cluster faults" in err
        rows = _logged(log)
        assert all(r["status"] == "ok" for r in rows) and 8 <= len(rows) < 24
        _stop(*procs)
        s, ws = start_cluster()
        procs += [s, *ws]
        p = subprocess.run(
            [sys.executable, "-m", "ftsmc.cli", "sweep", *args], env=ENV, capture_output=True, text=True, timeout=300
        )
        assert p.returncode == 0, p.stderr
        ids = [r["run_id"] for r in _logged(log)]
        assert len(ids) == 24 and len(set(ids)) == 24  # every run once
        inline = _cli(str(f), "--out", str(tmp_path / "inline"), "--workers", "1", "--no-progress")
        assert inline.returncode == 0
        assert (out / "table.csv").read_text() == (tmp_path / "inline" / "table.csv").read_text()
    finally:
        _stop(*procs)
        logf.close()


def test_parquet_table_typed_and_read_by_pandas(tmp_path):
    pd = pytest.importorskip("pandas")
    import pyarrow as pa

    t = sweep(GRID, tmp_path, workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "table.parquet")
    assert len(df) == len(t) == 12 and list(df.columns) == t.columns
    schema = t.arrow.schema
    assert schema.field("iae").type == pa.list_(pa.float64()) and schema.field("q0").type == pa.list_(pa.float64())
    assert schema.field("peak_torque_max").type == pa.float64() and schema.field("status").type == pa.string()
    assert schema.field("seed").type == pa.int64()
    ok = df[df.status == "ok"]
    assert len(ok) and all(len(v) == 2 and v[0] > 0 for v in ok.iae)
    np.testing.assert_array_equal(t.column("iae")[:, 1], [r["iae"][1] if r["iae"] else np.nan for r in t.rows])
    # the CSV flattens the lists; both tables list the runs in grid order
    import csv

    header = next(csv.reader(open(tmp_path / "table.csv")))
    assert header[:7] == ["run_id", "name", "params.alpha2", "q0_1", "q0_2", "seed", "status"] and "iae_2" in header
    assert df.run_id.tolist() == [r["run_id"] for r in t.rows]


def test_log_names_its_version_and_another_version_is_refused(tmp_path):
    import ftsmc
    from ftsmc.sweep import SweepVersionError

    small = Grid(BASE, {"params.alpha2": [2.0, 4.0]})
    sweep(small, tmp_path, workers=1, progress=False)
    log = tmp_path / "results.jsonl"
    lines = log.read_text().splitlines()
    assert json.loads(lines[0])["ftsmc_version"] == ftsmc.__version__
    log.write_text("\n".join([json.dumps({"ftsmc_version": "0.0.9"})] + lines[1:]) + "\n")
    more = Grid(BASE, {"params.alpha2": [2.0, 4.0, 8.0]})
    with pytest.raises(
        SweepVersionError,
        match=rf"written by ftsmc 0.0.9 and this is ftsmc {ftsmc.__version__}: "
        r"resuming would mix.*--allow-version-change",
    ):
        sweep(more, tmp_path, workers=1, progress=False)
    assert len(log.read_text().splitlines()) == 3  # nothing ran, nothing written
    t = sweep(more, tmp_path, workers=1, progress=False, allow_version_change=True)
    heads = [json.loads(x) for x in log.read_text().splitlines() if "ftsmc_version" in x]
    assert len(t) == 3 and [h["ftsmc_version"] for h in heads] == ["0.0.9", ftsmc.__version__]
    assert len(_logged(log)) == 3  # only the new run was run


class _Stop(BaseException):
    pass


def test_a_huge_grid_starts_at_once_and_a_too_large_one_is_refused(tmp_path):
    # 10^6 points: the first task goes out after a handful of points, not after expanding the grid
    consumed = []

    class Counting(Grid):
        def points(self):
            for n, p in enumerate(super().points(), start=1):
                consumed.append(n)
                yield p

    class StopAtFirst(ThreadPoolExecutor):
        def submit(self, fn, *args, **kw):
            raise _Stop(f"{consumed[-1]} points expanded at the first submission")

    huge = Counting(BASE, {"params.alpha2": list(np.linspace(2, 8, 1000)), "seed": list(range(1000))})
    assert len(huge) == 10**6
    with StopAtFirst(1) as ex, pytest.raises(_Stop) as got:
        sweep(huge, tmp_path / "huge", executor=ex, progress=False)
    assert consumed[-1] <= 64, got.value  # one chunk's worth
    too = Grid(BASE, {"params.alpha2": list(np.linspace(2, 8, 1001)), "seed": list(range(1000))})
    with pytest.raises(
        ParameterError,
        match=r"max_runs must be at least the grid's size to run it \(the grid has "
        r"1,001,000 runs; .*; got 1000000",
    ):
        sweep(too, tmp_path / "too", progress=False)
    assert not (tmp_path / "too").exists()
    with pytest.raises(ParameterError, match=r"max_runs must be at least .*the grid has 6 runs.*got 5"):
        sweep(Grid(BASE, {"params.alpha2": [2.0, 8.0], "seed": [0, 1, 2]}), None, max_runs=5, progress=False)


def test_values_checked_before_anything_runs_and_a_bad_combination_is_a_failed_run(tmp_path):
    from ftsmc import ScenarioError

    with pytest.raises(ScenarioError, match=r"^grid.T\[1\]: T must be > 0; got -1.0$"):
        sweep(Grid(BASE, {"seed": list(range(1000)), "T": [0.1, -1.0]}), tmp_path / "a", progress=False)
    assert not (tmp_path / "a" / "results.jsonl").exists()
    # each value valid alone, not together: that point is a failed run saying why, the others run
    g = Grid(BASE.replace(noise_std=None), {"dt": [1e-3, 2e-3], "control_period": [1e-3, 4e-3]})
    t = sweep(g, None, workers=1, progress=False)
    bad = t.failed()
    assert len(t) == 4 and len(bad) == 1 and bad[0]["dt"] == 2e-3 and bad[0]["control_period"] == 1e-3
    assert bad[0]["error"].startswith("ScenarioError: grid.control_period: control_period must be a whole multiple")
