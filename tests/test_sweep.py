import csv
import json

import numpy as np
import pytest

import ftsmc
from ftsmc import Scenario, ScenarioError
from ftsmc.sweep import Grid, load_sweep, run_id, sweep

BASE = Scenario(q0=(2.0, 0.5), T=0.3, dt=1e-3, name="s")
GRID = Grid(BASE, {"params.alpha2": [2.0, 8.0], "q0": [[2.0, 0.5], [1.0, 1.0], [6.0, 5.0]]})


def _strip(table):
    return [{k: v for k, v in r.items()} for r in table.rows]


def test_grid_expands_cartesian():
    ss = GRID.scenarios()
    assert len(ss) == 6
    assert {(s.params["alpha2"], s.q0) for s in ss} == {
        (a, tuple(q)) for a in (2.0, 8.0) for q in ([2.0, 0.5], [1.0, 1.0], [6.0, 5.0])
    }
    assert len({run_id(s) for s in ss}) == 6


@pytest.mark.parametrize(
    "axes, bad",
    [
        (
            {
                "params.alpha2": [1.0, 2.0, -1.0],
                "q0": [[1.0, 0.5], [2.0, 3.0], [1.0]],
                "seed": [0, 3],
                "name": ["a", "b"],
            },
            20,
        ),
        ({"e0_norm": [0.5, 1.0]}, 0),
        ({"dq0": [[0.1, 0.2], [0.1]], "params": [{"alpha2": 3.0, "c2": 2.0}, {"alpha2": 3.0, "nope": 1.0}]}, 3),
        ({"params.alpha2": [1.0, 2.0], "T": [0.01, 0.02]}, 0),  # a shared field swept: every point checked whole
    ],
)
def test_a_grid_point_is_the_scenario_from_dict_gives(axes, bad):
    """A grid over per-run fields checks only those per point (the base's others were checked once);
    each point is the Scenario (or the error) that Scenario.from_dict gives for its dict."""
    base = Scenario(q0=(2.0, 0.5), T=0.01, dt=1e-3, name="s", noise_std=(1e-3, 1e-2))
    n_errors = 0
    grid = Grid(base, axes)
    for values, _, scn in grid.points():
        d = grid._dict(list(values), list(values.values()))
        try:
            alone = Scenario.from_dict(d, "grid")
        except ScenarioError as exc:
            assert isinstance(scn, ScenarioError) and str(scn) == str(exc)
            n_errors += 1
            continue
        assert scn == alone and scn.to_dict() == alone.to_dict() and scn._params == alone._params
        assert scn._options == alone._options
    assert n_errors == bad


def test_e0_norm_axis_sets_the_initial_error():
    g = Grid(BASE, {"e0_norm": [1e-2, 1.0, 10.0]}, e0_direction=[1.0, -1.0])
    for s, n in zip(g.scenarios(), [1e-2, 1.0, 10.0]):
        from ftsmc.references import reference_from_dict

        e0 = np.array(s.q0) - reference_from_dict(s.reference)(0.0)[0]
        assert np.linalg.norm(e0) == pytest.approx(n) and e0[0] == pytest.approx(-e0[1])


def test_sweep_local_pool_records_failures_and_resumes(tmp_path):
    # at dt = 1e-3, q0 = [6, 5] (the paper's I3) diverges: recorded, not fatal
    t1 = sweep(GRID, tmp_path, workers=2, progress=False, save_runs=True)
    assert len(t1) == 6
    failed = t1.failed()
    assert len(failed) == 2 and all("SimulationDivergedError" in r["error"] for r in failed)
    ok = [r for r in t1.rows if r["status"] == "ok"]
    assert all(r["iae"][0] > 0 and r["peak_torque_max"] > 0 for r in ok)
    assert len(list((tmp_path / "runs").glob("*.npz"))) == 4
    header = next(csv.reader(open(tmp_path / "table.csv")))
    assert header[:10] == [
        "run_id",
        "name",
        "params.alpha2",
        "q0_1",
        "q0_2",
        "status",
        "error",
        "warnings",
        "iae_1",
        "iae_2",
    ]
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 7 and json.loads(lines[0])["ftsmc_version"] == ftsmc.__version__  # a header, then the runs
    # resume: nothing is run again
    t2 = sweep(GRID, tmp_path, workers=2, progress=False)
    assert _strip(t2) == _strip(t1)
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 7
    # a cut last line (interrupted writer) means that run is simply redone
    with open(tmp_path / "results.jsonl", "w") as fh:
        fh.write("\n".join(lines[:6]) + "\n" + lines[6][: len(lines[6]) // 2])
    t3 = sweep(GRID, tmp_path, workers=1, progress=False)
    assert _strip(t3) == _strip(t1)


def test_sweep_same_table_inline_pool_and_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    small = Grid(BASE, {"params.c2": [2.0, 4.0], "seed": [0, 1]})
    inline = sweep(small, None, workers=1, progress=False)
    pool = sweep(small, None, workers=2, progress=False)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        dask = sweep(small, None, executor=client.get_executor(), progress=False)
    assert _strip(inline) == _strip(pool) == _strip(dask)


def test_sweep_file(tmp_path):
    f = tmp_path / "sw.toml"
    f.write_text('[base]\nT = 0.2\ndt = 0.001\n[grid]\n"params.alpha2" = [2.0, 4.0]\n[options]\nsave_runs = true\n')
    grid, opts = load_sweep(f)
    assert len(grid.scenarios()) == 2 and opts == {"save_runs": True}
    f.write_text('[base]\nT = -1\n[grid]\n"params.alpha2" = [2.0]\n')
    with pytest.raises(ScenarioError, match=r"sw.toml: base.T: T must be > 0; got -1"):
        load_sweep(f)
    f.write_text('[base]\nT = 1\n[grid]\n"params.phi1" = [0.7, 0.2]\n')
    with pytest.raises(ScenarioError, match=r"params.phi1.*phi1 must lie in \(0.5, 1\)"):
        load_sweep(f)
    f.write_text("[grid]\nq0 = 3\n")
    with pytest.raises(ScenarioError, match="grid.q0: expected a non-empty list"):
        load_sweep(f)


def test_sweep_cli(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "sw.toml"
    f.write_text('[base]\nT = 0.2\ndt = 0.001\n[grid]\n"params.alpha2" = [2.0, 4.0]\n')
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "sweep",
            str(f),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "1",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "2 runs: 2 ok, 0 failed" in p.stdout and (tmp_path / "o" / "table.csv").is_file()


def test_chunks_of_other_disturbances_on_one_arm_build_its_robots_once(tmp_path, monkeypatch):
    """A worker builds a chunk's (plant, nominal) once per Scenario.robots_key (the robot, its loading
    options, mass scale and payload), however many chunk keys share it: ten cases of a tune are ten
    chunks but two robots."""
    import importlib

    execution = importlib.import_module("ftsmc.sweep.execution")
    monkeypatch.setattr(execution, "_ROBOTS", {})
    built = []
    real = Scenario.robots
    monkeypatch.setattr(Scenario, "robots", lambda self: built.append(self.robots_key()) or real(self))
    base = Scenario(T=0.01, dt=1e-3)
    scns = [base.replace(name=f"d{k}", disturbance={"kind": "paper", "scale": 0.1 * k}) for k in range(10)]
    scns += [
        base.replace(name=f"m{k}", mass_scale=1.1, disturbance={"kind": "paper", "scale": 0.1 * k}) for k in (1, 2)
    ]
    table = sweep(scns, tmp_path / "s", workers=1, progress=False)
    assert len(table.rows) == 12 and all(r["status"] == "ok" for r in table.rows)
    assert len({run_id(s) for s in scns}) == 12  # twelve runs in their own chunks
    assert sorted(set(built)) == sorted({base.robots_key(), scns[-1].robots_key()}) and len(built) == 2
