"""Sweeps: spec expansion and its errors, the results table and its resumption, lost runs
recorded, the summary, the CLI, and the same metrics on the process pool and on Ray."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

import mmqp
from mmqp import scenes
from mmqp.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main
from mmqp.errors import InvalidInputError, UnknownNameError
from mmqp.simulation import METRIC_UNITS
from mmqp.sweeps import engines, expand, load_spec, results, run_task, runner, summarize
from mmqp.sweeps.engines import run_local
from mmqp.sweeps.results import TIMING_COLUMNS
from mmqp.sweeps.spec import RunTask

pa = pytest.importorskip("pyarrow")  # the test extra installs it; see pyproject.toml
pq = pytest.importorskip("pyarrow.parquet")

#: Metrics that must be reproducible: all but the wall-clock ones.
EXACT = [k for k in METRIC_UNITS if k not in TIMING_COLUMNS]
#: Two shipped scenes at a 10 ms period: real avoidance, ~0.4 s a run.
FAST_SPEC = """
scenes = ["example1_equal", "head_on_arm"]
solvers = {solvers}
[override]
dt = 0.01
"""


def write_spec(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def short_scene(folder: Path, name: str, duration: float = 0.5) -> Path:
    """A copy of example1_equal lasting ``duration`` [s] at a 10 ms period."""
    scenario = mmqp.load_scenario("example1_equal")
    text = Path(mmqp.scenario.scenario_dir(), "example1_equal.toml").read_text()
    text = text.replace(f"duration = {scenario.duration}", f"duration = {duration}")
    text = text.replace(f"dt = {scenario.dt}", "dt = 0.01")
    path = folder / f"{name}.toml"
    path.write_text(text)
    assert mmqp.load_scenario(path).duration == duration
    return path


# ------------------------------------------------------------------------ spec
def test_spec_expands_every_combination(tmp_path: Path) -> None:
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for name in ("a", "b"):
        short_scene(scenes, name)
    spec = load_spec(
        write_spec(
            tmp_path,
            """
            scenes = ["example1_equal", "scenes/*.toml", "scenes/a.toml"]
            solvers = ["closed_form", "qp"]
            backends = ["daqp", "quadprog"]
            [override]
            duration = 0.3
            [grid]
            v_rep = [0.5, 1]
            pointed = [true, false]
            """,
        )
    )
    tasks = expand(spec)
    # 3 scenes (a.toml twice is one) × 4 grid points × (closed_form once + qp × 2 backends)
    assert len(tasks) == 3 * 4 * 3
    assert len({t.key for t in tasks}) == len(tasks)
    assert {t.labels["scene"] for t in tasks} == {"example1_equal", "a", "b"}
    assert {t.backend for t in tasks if t.solver == "closed_form"} == {"daqp"}
    for task in tasks:
        assert task.scenario.duration == 0.3
        assert task.scenario.params.v_rep == task.labels["grid_v_rep"]
        assert task.scenario.params.pointed == task.labels["grid_pointed"]
        assert task.labels["family"] == "" and task.labels["avoidable"] is None
    # The grid changes only the parameters it names.
    shipped = mmqp.load_scenario("example1_equal").params
    one = next(t for t in tasks if t.labels["scene"] == "example1_equal")
    assert dataclasses.replace(one.scenario.params, v_rep=shipped.v_rep, pointed=True) == shipped


@pytest.mark.parametrize(
    ("text", "error", "match"),
    [
        ('scenes = ["example1_equal"]\nsolver = ["qp"]', InvalidInputError, "unknown key.*solver"),
        ('scenes = ["example1_equal"]\n[grid]\nvrep = [1.0]', InvalidInputError, "'vrep' is not"),
        ('scenes = ["example1_equal"]\n[grid]\nv_rep = 1.0', InvalidInputError, "non-empty list"),
        ('scenes = ["example1_equal"]\n[grid]\nv_rep = [true]', InvalidInputError, "a number"),
        ('scenes = ["example1_equal"]\n[grid]\nzones = [1]', InvalidInputError, "true or false"),
        ('scenes = ["example1_equal"]\n[grid]\nv_rep = [-1.0]', InvalidInputError, "v_rep must"),
        ('scenes = ["example1_equal"]\nsolvers = ["newton"]', UnknownNameError, "newton"),
        ('scenes = ["example1_equal"]\nbackends = ["gurobo"]', UnknownNameError, "gurobo"),
        ('scenes = ["nowhere/*.toml"]', InvalidInputError, "matches no file"),
        ('scenes = ["no_such_scene"]', UnknownNameError, "no_such_scene"),
        ('scenes = ["example1_equal"]\ntime_limit_s = 0', InvalidInputError, "time_limit_s"),
        ('solvers = ["qp"]', InvalidInputError, "scenes"),
        ('scenes = ["example1_equal"]\n[override]\ndt = 9.0', InvalidInputError, "dt must be"),
        ('scenes = ["example1_equal"]\n[[generate]]\ncount = 3', InvalidInputError, "family"),
        ("scenes = [", InvalidInputError, "not valid TOML"),
    ],
)
def test_bad_spec_is_refused_naming_the_value(tmp_path, text, error, match) -> None:
    with pytest.raises(error, match=match):
        expand(load_spec(write_spec(tmp_path, text)))


def test_two_scenes_with_one_name_are_refused(tmp_path: Path) -> None:
    for sub in ("x", "y"):
        (tmp_path / sub).mkdir()
        short_scene(tmp_path / sub, "same")
    spec = load_spec(write_spec(tmp_path, 'scenes = ["*/same.toml"]'))
    with pytest.raises(InvalidInputError, match="both named 'same'"):
        expand(spec)


# ------------------------------------------------------------------------ running
def test_sweep_rows_are_the_runs_and_a_rerun_resumes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    one = write_spec(tmp_path, FAST_SPEC.format(solvers='["closed_form"]'), "one.toml")
    before = time.time()
    first = mmqp.sweep(one, out, workers=2, keep_logs=True, summary=False)
    after = time.time()
    assert first.num_rows == 2
    rows = {r["scene"]: r for r in first.to_pylist()}
    for scene, row in rows.items():
        direct = mmqp.simulate(mmqp.load_scenario(scene).with_dt(0.01))
        assert {k: row[k] for k in EXACT} == {k: float(direct.metrics[k]) for k in EXACT}
        assert row["ok"] == direct.ok and row["failures"] == "; ".join(direct.failures)
        assert row["error"] == "" and row["wall_s"] > 0
        assert before <= row["started_at"] <= row["started_at"] + row["wall_s"] <= after
        assert row["run_key"] == f"{scene}/closed_form/daqp/dt=0.01"
        saved = json.loads(
            (out / "logs" / row["run_key"].replace("/", "__") / "metrics.json").read_text()
        )
        assert saved["metrics"]["min_distance"] == pytest.approx(row["min_distance"], abs=0)
    csv = (out / "results.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith('"run_key","scene"')
    assert pq.read_table(out / "results.parquet").equals(first)

    # A second spec with one more solver: only the new runs run, the old rows stay as they were.
    two = write_spec(tmp_path, FAST_SPEC.format(solvers='["closed_form", "qp"]'), "two.toml")
    second = mmqp.sweep(two, out, workers=2, summary=False)
    assert second.num_rows == 4
    assert second.slice(0, 2).equals(first)  # wall_s included: these were not rerun
    assert sorted(second["solver"].to_pylist()[2:]) == ["qp", "qp"]


def test_the_engine_gets_the_longest_runs_first_and_the_table_keeps_the_spec_order(
    tmp_path: Path, monkeypatch
) -> None:
    """Longest first, so that two workers finish together: a long run handed out last keeps
    one worker busy alone at the end."""
    for name, duration in (("a_short", 0.2), ("b_long", 0.6), ("c_mid", 0.4)):
        short_scene(tmp_path, name, duration)
    spec = write_spec(tmp_path, 'scenes = ["a_short.toml", "b_long.toml", "c_mid.toml"]')
    handed: list[str] = []

    def recording(tasks, *args, **kwargs):
        handed.extend(t.labels["scene"] for t in tasks)
        return engines.run(tasks, *args, **kwargs)

    monkeypatch.setattr(runner, "run", recording)
    table = mmqp.sweep(spec, tmp_path / "out", workers=1, summary=False)
    assert handed == ["b_long", "c_mid", "a_short"]
    assert table["scene"].to_pylist() == ["a_short", "b_long", "c_mid"]


def test_run_that_raises_becomes_a_row_with_its_error() -> None:
    scenario = mmqp.load_scenario("example1_equal")
    task = RunTask("k", scenario, "no_such_solver", "daqp", {})
    outcome = run_task(task)
    assert outcome["ok"] is False
    assert outcome["error"].startswith("UnknownNameError") and "no_such_solver" in outcome["error"]
    assert all(v is None for v in outcome["metrics"].values())


def _dies_or_hangs(task: RunTask) -> dict:
    """A run function that kills its worker for key 'die' and never ends for key 'hang'."""
    if task.key == "die":
        os._exit(3)
    if task.key == "hang":
        time.sleep(120)
    return run_task(task)


def test_local_pool_records_dead_and_timed_out_runs_and_goes_on() -> None:
    scenario = mmqp.load_scenario("example1_equal")
    scenario = dataclasses.replace(scenario.with_dt(0.01), duration=0.1)
    keys = ["die", "ok1", "hang", "ok2", "ok3"]
    tasks = [RunTask(k, scenario, "closed_form", "daqp", {}) for k in keys]
    start = time.perf_counter()
    got = {task.key: outcome for task, outcome in run_local(tasks, 2, 2.0, _dies_or_hangs)}
    assert time.perf_counter() - start < 30
    assert set(got) == set(keys)
    assert got["die"]["error"] == "worker died (exit code 3)"
    assert got["hang"]["error"].startswith("time limit 2 s exceeded")
    assert got["hang"]["wall_s"] >= 2.0
    for key in ("ok1", "ok2", "ok3"):
        assert got[key]["error"] == "" and got[key]["ok"]


def _blas_threads(task: RunTask) -> dict:
    """A run function reporting its process's BLAS thread counts as its error text."""
    from threadpoolctl import threadpool_info

    counts = sorted({pool["num_threads"] for pool in threadpool_info()})
    return {**run_task(task), "error": str(counts)}


def test_a_local_pool_worker_runs_numpy_on_one_thread() -> None:
    """One task per core, so one BLAS thread per worker: forked workers kept numpy's own pool
    (OpenBLAS on every core), and 2 workers on 2 cores slowed every run by a third."""
    pytest.importorskip("threadpoolctl")
    scenario = dataclasses.replace(mmqp.load_scenario("example1_equal").with_dt(0.01), duration=0.1)
    tasks = [RunTask(k, scenario, "closed_form", "daqp", {}) for k in ("a", "b")]
    got = [outcome["error"] for _, outcome in run_local(tasks, 2, 30.0, _blas_threads)]
    assert got == ["[1]", "[1]"]


# ------------------------------------------------------------------------ summary
def _row(solver: str, margin: float | None, ok: bool, error: str = "", **extra) -> dict:
    return {
        "solver": solver,
        "backend": "daqp",
        "family": extra.pop("family", ""),
        "avoidable": extra.pop("avoidable", None),
        "min_margin_to_r_min": margin,
        "delta_L": None if margin is None else abs(margin),
        "final_position_error": None if margin is None else 0.01,
        "path_deviation_max": None,
        "wall_s": 1.0,
        "ok": ok,
        "error": error,
        **extra,
    }


def test_summary_counts_success_and_entries_into_r_min_per_group() -> None:
    rows = [
        _row("qp", -0.02, False, family="crossing", avoidable=True, grid_v_rep=0.5),
        _row("qp", 0.05, True, family="crossing", avoidable=True, grid_v_rep=1.0),
        _row("qp", -0.01, False, family="crossing", avoidable=False, grid_v_rep=1.0),
        _row("qp", None, False, "time limit", family="crossing", avoidable=False, grid_v_rep=1.0),
        _row("closed_form", 0.10, True, family="crossing", avoidable=True, grid_v_rep=0.5),
        _row("closed_form", float("inf"), True, grid_v_rep=0.5),  # a file, no obstacle
    ]
    summary = summarize(rows)
    assert summary.groupings() == ["", "family", "avoidable", "grid_v_rep"]
    qp = next(g for g in summary.groups if g.by == "" and g.method == "qp/daqp")
    assert (qp.runs, qp.ok, qp.errors, qp.r_min_entries) == (4, 1, 1, 2)
    assert qp.success_rate == 0.25
    margins = np.array([-0.02, 0.05, -0.01])
    assert qp.stats["min_margin_to_r_min"] == (np.median(margins), np.percentile(margins, 5))
    assert qp.stats["delta_L"][1] == np.percentile(np.abs(margins), 95)
    assert "path_deviation_max" not in qp.stats  # no finite value
    split = {(g.value, g.method): g.r_min_entries for g in summary.groups if g.by == "avoidable"}
    assert split == {
        (True, "qp/daqp"): 1,
        (False, "qp/daqp"): 1,
        (True, "closed_form/daqp"): 0,
        (None, "closed_form/daqp"): 0,
    }
    families = {(g.value, g.method) for g in summary.groups if g.by == "family"}
    assert ("(files)", "closed_form/daqp") in families
    assert np.isinf(summary.margins["closed_form/daqp"]).sum() == 0  # finite margins only
    text = summary.to_text()
    assert "### By family and solver" in text and "| qp/daqp | 4 | 25.0 % | 1 | 2 |" in text
    json.dumps(summary.to_dict())  # JSON-ready


def test_throughput_counts_the_time_runs_were_in_flight_not_the_pauses() -> None:
    def rows(*spans: tuple[float, float]) -> list[dict]:
        return [_row("qp", 0.1, True, started_at=a, wall_s=b - a) for a, b in spans]

    two_workers = rows((100, 110), (100, 108), (108, 116), (110, 120), (116.5, 119))
    speed = summarize(two_workers).throughput
    assert speed is not None and (speed.runs, speed.sweep_s) == (5, 20.0)
    assert speed.runs_s == pytest.approx(10 + 8 + 8 + 10 + 2.5)
    assert speed.runs_per_min == pytest.approx(15.0) and speed.in_flight == pytest.approx(1.925)
    # A gap with nothing in flight shorter than the median run (8 s) is the engine's, counted;
    # a longer one is a pause (the sweep resumed later), not counted.
    engine_gap = summarize(rows((0, 8), (8.5, 16.5), (17, 25))).throughput
    assert engine_gap is not None and engine_gap.sweep_s == 25.0
    resumed = summarize(rows((0, 8), (8, 16), (500, 508))).throughput
    assert resumed is not None and resumed.sweep_s == 24.0 and resumed.runs == 3
    text = summarize(two_workers).to_text()
    assert "Throughput: 5 runs in 20.0 s of runs in flight, 15.0 runs/min" in text
    assert summarize(two_workers).to_dict()["throughput"]["in_flight"] == pytest.approx(1.925)
    # Tables written before runs had a start time: no throughput, said as such.
    old = summarize([_row("qp", 0.1, True)])
    assert old.throughput is None and "Throughput" not in old.to_text()
    assert old.to_dict()["throughput"] is None


def test_summary_figure_draws_the_success_rates() -> None:
    import matplotlib.pyplot as plt

    rows = [_row("qp", 0.1, True), _row("qp", -0.1, False), _row("closed_form", 0.2, True)]
    fig = mmqp.sweeps.plot_summary(summarize(rows))
    try:
        heights = sorted(p.get_height() for p in fig.axes[0].patches)
        assert heights == [50.0, 100.0]
        assert fig.axes[1].get_xlabel() == "min margin to r_min [m]"
        # one colour per solver in both panels (the histogram once drew them in another order)
        bars = {c.get_label(): c.patches[0].get_facecolor()[:3] for c in fig.axes[0].containers}
        hists = {
            c.patches[0].get_label(): c.patches[0].get_facecolor()[:3]
            for c in fig.axes[1].containers
        }
        assert set(bars) == set(hists) == {"qp/daqp", "closed_form/daqp"}
        assert bars == hists and len(set(bars.values())) == 2
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------ command line
def test_cli_sweep_then_summary(tmp_path: Path, capsys) -> None:
    spec = write_spec(tmp_path, FAST_SPEC.format(solvers='["closed_form"]'))
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--json"]) == EXIT_OK
    report = json.loads(capsys.readouterr().out)
    assert report["runs"] == 2 and report["errors"] == 0
    assert all(Path(f).is_file() for f in report["files"])
    by_solver = [g for g in report["groups"] if g["by"] == ""]
    assert by_solver[0]["runs"] == 2
    assert main(["sweep", "--summary", str(out)]) == EXIT_OK
    printed = capsys.readouterr().out
    assert printed == (out / "summary.md").read_text() and "### By solver" in printed


def test_cli_sweep_run_over_its_time_limit_exits_1(tmp_path: Path, capsys) -> None:
    # Example 1 in qp mode: 2 500 ticks of ~0.25 ms here, so the run needs ≥ 6× its limit (a
    # worker forked from a warm process runs a closed-form Example 1 in under 0.5 s)
    spec = write_spec(tmp_path, 'scenes = ["example1_equal"]\nsolvers = ["qp"]\ntime_limit_s = 0.1')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == EXIT_FAILED
    printed = capsys.readouterr().out
    assert "1 with an error" in printed and "time limit 0.1 s exceeded" in printed
    row = pq.read_table(out / "results.parquet").to_pylist()[0]
    assert row["ok"] is False and row["min_distance"] is None and 0.1 <= row["wall_s"] < 2.0


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "--summary", "{tmp}/empty"],
        ["sweep", "{tmp}/spec.toml"],
        ["sweep", "{tmp}/missing.toml", "--out", "{tmp}/o"],
        ["sweep", "{tmp}/spec.toml", "--out", "{tmp}/o", "--workers", "0"],
        ["sweep", "{tmp}/spec.toml", "--out", "{tmp}/o", "--address", "auto"],
    ],
)
def test_cli_sweep_bad_input_exits_2(tmp_path: Path, argv, capsys) -> None:
    write_spec(tmp_path, FAST_SPEC.format(solvers='["closed_form"]'))
    (tmp_path / "empty").mkdir()
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(args) == EXIT_BAD_INPUT
    assert "mmqp: error:" in capsys.readouterr().err


# ------------------------------------------------------------------------ generated scenes
def test_generated_scenes_are_rows_with_their_family(tmp_path: Path) -> None:
    """[[generate]] runs mmqp.scenes.generate's scenes (the stress-suite generator)."""
    from mmqp.scenes import generate

    spec = write_spec(
        tmp_path,
        """
        solvers = ["closed_form"]
        [override]
        duration = 0.2
        dt = 0.01
        [[generate]]
        family = "crossing_tool"
        count = 2
        seed = 1
        """,
    )
    table = mmqp.sweep(spec, tmp_path / "out", workers=2)
    rows = table.to_pylist()
    scenes = generate("crossing_tool", 2, 1)
    assert [r["scene"] for r in rows] == ["crossing_tool_s1_0000", "crossing_tool_s1_0001"]
    assert [r["family"] for r in rows] == ["crossing_tool", "crossing_tool"]
    assert [r["avoidable"] for r in rows] == [bool(s.avoidable) for s in scenes]
    assert [r["target_blocked"] for r in rows] == [bool(s.target_blocked) for s in scenes]
    assert "### By family and solver" in (tmp_path / "out" / "summary.md").read_text()


# ------------------------------------------------------------------------ Ray
def test_ray_engine_gives_the_pool_metrics_bit_for_bit_and_records_lost_runs(tmp_path) -> None:
    """One local Ray instance of 2 CPUs (a start takes ~10 s): the spec's runs give the process
    pool's rows exactly (wall-clock columns aside); a run whose worker dies and one over its
    time limit come back as rows with their error; the instance started is shut down."""
    ray = pytest.importorskip("ray")
    spec = write_spec(tmp_path, FAST_SPEC.format(solvers='["qp"]'))
    local = mmqp.sweep(spec, tmp_path / "local", engine="local", workers=2, summary=False)
    scenario = dataclasses.replace(mmqp.load_scenario("example1_equal"), duration=0.1)
    lost = [RunTask(k, scenario, "closed_form", "daqp", {}) for k in ("hang", "die")]

    def dies_or_hangs(task: RunTask) -> dict:  # nested: Ray ships it by value to its workers
        if task.key == "die":
            os._exit(3)
        if task.key == "hang":
            time.sleep(300)
        return run_task(task)

    tasks = expand(load_spec(spec))
    # The time limit leaves the real runs room on a loaded machine (a Ray worker's first run
    # imports mmqp and loads its kernels: over 10 s when both cores run other work).
    outcomes = mmqp.sweeps.run([*lost, *tasks], "ray", 2, 30.0, function=dies_or_hangs)
    by_key = {task.key: outcome for task, outcome in outcomes}
    assert not ray.is_initialized()
    assert by_key["die"]["error"].startswith("worker died") and not by_key["die"]["ok"]
    assert by_key["hang"]["error"] == "time limit 30 s exceeded: run stopped"  # by its worker
    assert 30.0 <= by_key["hang"]["wall_s"] < 40.0  # counted from the run's start there
    remote = results.table(None, [results.row(t, by_key[t.key]) for t in tasks], local.schema)
    assert remote.num_rows == local.num_rows == 2
    timing = list(TIMING_COLUMNS)
    assert remote.drop_columns(timing).equals(local.drop_columns(timing))


def test_the_shipped_stress_spec_is_the_stress_suite() -> None:
    """docs/examples/stress_suite.toml: every family of mmqp.scenes, 42 scenes each (seed 0),
    the three solvers — the suite of docs/stress.md, scene for scene."""
    spec = load_spec(Path(__file__).parents[1] / "docs" / "examples" / "stress_suite.toml")
    tasks = expand(spec)
    assert len(tasks) == len(scenes.FAMILIES) * 42 * 3
    assert {t.solver for t in tasks} == {"closed_form", "qp_equivalent", "qp"}
    names = [t.scenario.name for t in tasks if t.solver == "qp"]
    assert names == [s.scenario.name for s in scenes.generate_suite(42, 0)]


@pytest.mark.parametrize("name, runs", [("sweep.toml", 16), ("sweep_throughput.toml", 20)])
def test_the_shipped_sweep_specs_expand_to_their_runs(name: str, runs: int) -> None:
    """docs/examples' sweep specs (the example of docs/sweeps.md, the throughput measurement's)
    load, and name only scenarios that exist."""
    tasks = expand(load_spec(Path(__file__).parents[1] / "docs" / "examples" / name))
    assert len(tasks) == runs
    assert all(task.scenario.duration > 0.0 for task in tasks)


def test_a_local_ray_instance_starts_without_the_reporting_a_sweep_never_reads() -> None:
    """The settings are added where the environment has none, never over a user's own."""
    from mmqp.sweeps.ray_engine import QUIET_CONTROL_PLANE, quiet_control_plane

    env = {"RAY_enable_metrics_collection": "1"}
    added = quiet_control_plane(env)
    assert env["RAY_enable_metrics_collection"] == "1"  # the user's value is kept
    assert "RAY_enable_metrics_collection" not in added
    assert {k: env[k] for k in QUIET_CONTROL_PLANE if k in added} == added
    assert set(env) == set(QUIET_CONTROL_PLANE)
    assert quiet_control_plane(env) == {}  # a second call adds nothing
