"""The ``mmqp`` command line, in process (``mmqp.cli.main``) and once through the entry point."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mmqp
from mmqp.cli import EXIT_BAD_INPUT, EXIT_ENVIRONMENT, EXIT_FAILED, EXIT_OK, main
from mmqp.scenario import list_scenarios

SCENARIOS = (
    "example1_equal",
    "example1_base",
    "example1_arm",
    "example2_nullspace",
    "example3_zones",
)
METRICS = (
    "L_planned",
    "L_effective",
    "delta_L",
    "ee_speed_max",
    "v_max",
    "omega_max",
    "qdot_max",
    "min_distance",
    "min_margin_to_r_min",
    "final_position_error",
    "stop_ticks",
    "saturated_ticks",
    "ticks",
)
FIGURES = ("distance.png", "velocities.png", "ee_velocity.png", "gains.png", "top_view.png")
FAST = ("--dt", "0.01")  # 10 ms keeps every scenario under ~2 s; all stay stop-free there

MINIMAL = """
description = "cli test"
duration = 1.0
dt = 0.01
[start]
position = [0.5, 0.0, 1.1]
[target]
position = [0.5, 0.0, 1.1]
"""


def test_exit_codes_are_distinct():
    assert (EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_ENVIRONMENT) == (0, 1, 2, 3)


def test_list_prints_all_scenarios(capsys):
    assert main(["list"]) == EXIT_OK
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert len(lines) == len(list_scenarios())
    assert set(SCENARIOS) <= set(list_scenarios())
    for name, description in list_scenarios().items():
        assert any(line.startswith(name) and description in line for line in lines), name


def test_installed_entry_point_lists_scenarios():
    script = Path(sys.executable).with_name("mmqp")
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "mmqp.cli"]
    done = subprocess.run(
        [*command, "list"], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    for name in SCENARIOS:
        assert name in done.stdout


def test_the_command_line_offers_the_library_s_solvers():
    from mmqp.cli import SOLVERS

    assert mmqp.cli.SOLVERS == mmqp.SOLVERS == SOLVERS


HEAVY = ("mujoco", "mink", "qpsolvers", "numba", "matplotlib")


def test_help_and_list_import_nothing_heavy():
    """``mmqp --help`` and ``mmqp list`` need neither MuJoCo nor the QP stack nor the kernels."""
    code = (
        "import sys, contextlib, io\n"
        "from mmqp.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['list'])\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_import_mmqp_is_lazy_and_complete():
    code = (
        "import sys, mmqp\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules])\n"
        "missing = [n for n in mmqp.__all__ if not hasattr(mmqp, n)]\n"
        "print(missing, 'mujoco' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.strip().splitlines()
    assert first == "[]"  # nothing heavy on import
    assert second == "[] True"  # every public name resolves, and loads what it needs


def test_run_json_prints_one_object(capsys):
    assert main(["run", "example1_equal", "--json", "--quiet"]) == EXIT_OK  # default dt = 2 ms
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1
    payload = json.loads(lines[0])
    assert set(payload) == {"scenario", "solver", "backend", "metrics", "ok", "failures", "files"}
    assert payload["scenario"] == "example1_equal"
    assert payload["solver"] == "closed_form"
    assert payload["backend"] is None  # the closed form has no QP backend
    metrics = payload["metrics"]
    for metric in METRICS:
        assert metric in metrics, metric
        assert np.isfinite(metrics[metric]), metric
    assert metrics["ticks"] == 2501
    for count in ("ticks", "stop_ticks", "saturated_ticks", "fallback_ticks"):
        assert type(metrics[count]) is int, count  # "2501", not "2501.0"
    assert metrics["stop_ticks"] == 0
    assert payload["ok"] is True and payload["failures"] == []
    assert payload["files"] == []
    assert "%" not in captured.err  # --json implies no progress bar


def test_run_table_output(capsys):
    assert main(["run", "example1_equal", *FAST, "--quiet"]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.startswith("example1_equal (closed_form):")
    for metric in METRICS:
        assert metric in out
    assert "p99 includes preemption" in out and "`mmqp bench`" in out  # not speed figures


def test_run_writes_outputs_and_plots(tmp_path, capsys):
    out_dir = tmp_path / "results"
    code = main(["run", "example1_equal", *FAST, "--out", str(out_dir), "--plot", "--quiet"])
    assert code == EXIT_OK
    for name in ("metrics.json", "log.npz", *FIGURES):
        path = out_dir / name
        assert path.is_file(), name
        assert path.stat().st_size > 0, name
    for name in FIGURES:
        assert (out_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    saved = json.loads((out_dir / "metrics.json").read_text())
    assert set(saved) == {"scenario", "solver", "backend", "metrics", "ok", "failures"}
    assert saved["scenario"] == "example1_equal"
    assert saved["metrics"]["ticks"] == 501
    with np.load(out_dir / "log.npz") as log:
        assert log["u"].shape == (501, 8)
        assert log["t"][-1] == pytest.approx(5.0, abs=1e-12)
    out = capsys.readouterr().out
    for name in ("metrics.json", "log.npz", *FIGURES):
        assert f"wrote {out_dir / name}" in out


def test_result_save_writes_the_json_record(tmp_path, capsys):
    """The API's Result.save and `mmqp run --json` write one schema, value for value."""
    assert main(["run", "example1_equal", *FAST, "--json", "--quiet"]) == EXIT_OK
    printed = json.loads(capsys.readouterr().out)
    result = mmqp.simulate(mmqp.load_scenario("example1_equal").with_dt(0.01))
    saved = json.loads((result.save(tmp_path) / "metrics.json").read_text())
    assert saved["backend"] is None  # the closed form's, as in --json
    assert type(saved["metrics"]["chatter_ticks"]) is int
    timing = {"tick_us_median", "tick_us_p99"}  # wall clock: differs run to run
    for record in (printed, saved):
        record.pop("files", None)
        for key in timing:
            record["metrics"].pop(key)
    assert saved == printed


@pytest.mark.parametrize("name", sorted(list_scenarios()))
def test_every_shipped_scenario_runs(name, capsys):
    """Every shipped scenario runs; its exit code and stderr are its verdict; the paper's
    scenarios succeed (some others, e.g. a target an obstacle parks on, fail honestly)."""
    code = main(["run", name, *FAST, "--json", "--quiet"])
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    assert payload["scenario"] == name
    assert payload["ok"] == (payload["failures"] == [])
    assert code == (EXIT_OK if payload["ok"] else EXIT_FAILED)
    for reason in payload["failures"]:
        assert reason in captured.err
    if name in SCENARIOS:
        assert payload["ok"], payload["failures"]
        assert payload["metrics"]["stop_ticks"] == 0
        margin = payload["metrics"]["min_margin_to_r_min"]  # null (JSON) without obstacles
        assert margin is None or margin >= 0.0


def test_run_toml_path(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(MINIMAL)
    assert main(["run", str(path), "--json", "--quiet"]) == EXIT_OK
    payload = json.loads(capsys.readouterr().out)
    assert payload["scenario"] == "mine"
    assert payload["metrics"]["ticks"] == 101


def test_run_with_stops_exits_1(tmp_path, capsys):
    """An obstacle parked on the tool: every tick stops, the run counts as failed."""
    path = tmp_path / "blocked.toml"
    path.write_text(MINIMAL + "[[obstacles]]\nstart = [0.5, 0.0, 1.1]\n")
    assert main(["run", str(path), "--json", "--quiet"]) == EXIT_FAILED
    payload = json.loads(capsys.readouterr().out)
    assert payload["metrics"]["stop_ticks"] == payload["metrics"]["ticks"]


# ----------------------------------------------------------------------------- error paths
def test_unknown_scenario(capsys):
    assert main(["run", "example9", "--quiet"]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "mmqp: error: scenario 'example9' does not exist" in captured.err
    for name in SCENARIOS:
        assert name in captured.err


def test_unknown_solver_rejected_by_argparse(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "example1_equal", "--solver", "simplex"])
    assert info.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "invalid choice: 'simplex'" in err
    assert "closed_form" in err


def test_missing_command_rejected_by_argparse(capsys):
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == EXIT_BAD_INPUT
    assert "required" in capsys.readouterr().err


def test_malformed_toml_file(tmp_path, capsys):
    path = tmp_path / "broken.toml"
    path.write_text("duration = = 5\n")
    assert main(["run", str(path), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "mmqp: error:" in err
    assert "broken.toml: not valid TOML" in err


def test_invalid_scenario_key(tmp_path, capsys):
    path = tmp_path / "typo.toml"
    path.write_text(MINIMAL + "colour = 1\n")
    assert main(["run", str(path), "--quiet"]) == EXIT_BAD_INPUT
    assert "unknown key(s) ['colour']" in capsys.readouterr().err


def test_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    target = blocker / "results"
    assert main(["run", "example1_equal", *FAST, "--out", str(target), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"mmqp: error: cannot write results to '{target}'" in err
    assert blocker.read_text() == "not a folder"


def test_plot_without_out(capsys):
    assert main(["run", "example1_equal", "--plot", "--quiet"]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert "--plot needs --out" in captured.err
    assert captured.out == ""


@pytest.mark.parametrize("dt", ["0", "-0.01", "10"])
def test_invalid_dt(dt, capsys):
    assert main(["run", "example1_equal", "--dt", dt, "--quiet"]) == EXIT_BAD_INPUT
    assert "dt must be in (0, duration = 5.0] s" in capsys.readouterr().err


# ----------------------------------------------------------------------- compare, bench, view
def test_compare_prints_table_and_writes_files(tmp_path, capsys):
    code = main(
        [
            "compare",
            "example1_equal",
            "--solvers",
            "closed_form,qp_equivalent,qp",
            "--backends",
            "daqp,quadprog",
            *FAST,
            "--out",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert code == EXIT_OK
    out = capsys.readouterr().out
    # closed form once, then each QP solver with each backend
    table = [line for line in out.splitlines() if line.startswith("|")]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in table[2:]]
    assert [row[:2] for row in cells] == [
        ["closed_form", "–"],
        ["qp_equivalent", "daqp"],
        ["qp_equivalent", "quadprog"],
        ["qp", "daqp"],
        ["qp", "quadprog"],
    ]
    assert max(len(line) for line in out.splitlines() if "wrote" not in line) <= 100
    for name in ("compare.md", "compare.csv", "compare.png"):
        assert (tmp_path / name).stat().st_size > 0
    csv_lines = (tmp_path / "compare.csv").read_text().strip().splitlines()
    assert len(csv_lines) == 1 + 5  # header + closed form + 2 solvers x 2 backends
    assert "–" not in (tmp_path / "compare.csv").read_text()  # missing cells are empty
    assert csv_lines[1].startswith("closed_form,,")
    for row in (tmp_path / "compare.md").read_text().strip().splitlines()[2:]:
        median, p99 = row.strip(" |").split(" | ")[-2:]  # whole microseconds
        assert median.isdigit() and p99.isdigit(), row


def test_compare_json_rows(capsys):
    code = main(
        ["compare", "example1_equal", "--solvers", "closed_form,qp", *FAST, "--json", "--quiet"]
    )
    assert code == EXIT_OK
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert [r["solver"] for r in rows] == ["closed_form", "qp"]
    assert [r["backend"] for r in rows] == [None, "daqp"]
    assert rows[0]["comparison"]["deviation_from_closed_form"] == 0.0
    assert rows[1]["comparison"]["limit_violations"] == 0
    assert all(type(r["metrics"]["ticks"]) is int for r in rows)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["compare", "example1_equal", "--solvers", "simplex"], "solver 'simplex' does not exist"),
        (["compare", "example1_equal", "--backends", "nope"], "QP backend 'nope' does not exist"),
        (["bench", "example1_equal", "--solvers", "simplex"], "solver 'simplex' does not exist"),
        (["run", "example1_equal", "--backend", "nope", "--solver", "qp"], "daqp"),
        (["run", "example1_equal", "--video", "x.mp4", "--size", "big"], "WIDTHxHEIGHT"),
    ],
)
def test_bad_names_exit_2(argv, message, capsys):
    assert main(argv) == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("repeat", [1, 2])
def test_bench_reports_median_and_p99(capsys, repeat):
    argv = ["bench", "example1_equal", "--solvers", "closed_form,qp", *FAST, "--json"]
    code = main([*argv, "--repeat", str(repeat)])
    assert code == EXIT_OK
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert [r["solver"] for r in rows] == ["closed_form", "qp"]
    for row in rows:
        assert 0 < row["tick_us_median"] <= row["tick_us_p99"] <= row["tick_us_p999"]
        assert row["tick_us_p999"] <= row["tick_us_max"]
        assert row["ticks"] == 501 * repeat  # the runs' ticks are pooled
        assert row["yardstick_us_median"] > 0
        assert row["ratio"] == pytest.approx(row["tick_us_median"] / row["yardstick_us_median"])


def test_bench_table_names_the_yardstick_and_the_targets(capsys):
    argv = ["bench", "example1_equal", "--solvers", "qp,closed_form", *FAST, "--repeat", "1"]
    assert main(argv) == EXIT_OK
    out = capsys.readouterr().out
    assert "solve_ik" in out and "ratio" in out
    assert "targets (ratio of medians): qp ≤ 0.50, closed_form ≤ 0.50" in out
    verdicts = [line.strip() for line in out.splitlines() if line.startswith("    qp/daqp: ")]
    assert len(verdicts) == 1 and "vs ≤ 0.50 (" in verdicts[0] and "p99/median" in verdicts[0]
    assert any(line.startswith("    closed_form: ratio ") for line in out.splitlines())


def test_bench_profile_reports_the_calls_a_tick(capsys):
    argv = ["bench", "example1_equal", "--solvers", "closed_form", *FAST, "--repeat", "1"]
    assert main([*argv, "--profile", "4", "--json"]) == EXIT_OK
    row = json.loads(capsys.readouterr().out)
    assert row["calls_ratio"] == pytest.approx(
        row["calls_per_tick"] / row["yardstick_calls_per_tick"]
    )
    assert len(row["profile"]) == 4
    assert {"function", "calls_per_tick", "own_us_per_tick"} == set(row["profile"][0])
    assert main([*argv, "--profile"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "calls a tick (cProfile)" in out and "the yardstick's" in out
    assert main([*argv, "--profile", "-1"]) == EXIT_BAD_INPUT
    assert "--profile must be an integer >= 0, got -1" in capsys.readouterr().err


def test_bench_rejects_a_repeat_below_one(capsys):
    assert main(["bench", "example1_equal", "--repeat", "0"]) == EXIT_BAD_INPUT
    assert "--repeat must be an integer >= 1, got 0" in capsys.readouterr().err


def test_view_without_display_points_to_video(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "example1_equal"]) == EXIT_ENVIRONMENT
    err = capsys.readouterr().err
    assert "no display" in err
    assert "--video" in err


def test_render_and_run_video_write_files(tmp_path, capsys):
    os.environ.setdefault("MUJOCO_GL", "egl")
    video = tmp_path / "ex1.mp4"
    code = main(
        [
            "render",
            "example1_equal",
            str(video),
            "--dt",
            "0.05",
            "--fps",
            "5",
            "--size",
            "160x120",
            "--quiet",
            "--json",
        ]
    )
    assert code == EXIT_OK
    rendered = json.loads(capsys.readouterr().out)
    assert rendered == {"video": str(video), "solver": "closed_form", "backend": None}
    assert video.stat().st_size > 1000
    gif = tmp_path / "ex1.gif"
    code = main(
        [
            "run",
            "example1_equal",
            "--dt",
            "0.05",
            "--video",
            str(gif),
            "--fps",
            "5",
            "--size",
            "160x120",
            "--quiet",
        ]
    )
    assert code == EXIT_OK
    assert gif.stat().st_size > 1000
    assert f"wrote {gif}" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--size", "4000x100"], "exceeds the model's offscreen buffer"),
        (["--fps", "0"], "--fps must be > 0"),
    ],
)
def test_run_video_bad_options_exit_2_before_the_run(tmp_path, extra, message, capsys):
    argv = ["run", "example3_zones", "--video", str(tmp_path / "x.mp4"), "--quiet", *extra]
    assert main(argv) == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


# ------------------------------------------------------------ exit codes and their messages
def test_missing_path_says_file_not_found(tmp_path, capsys):
    missing = tmp_path / "nowhere" / "mine.toml"
    assert main(["run", str(missing), "--quiet"]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err.strip() == f"mmqp: error: file not found: {missing}"


def test_a_bad_file_is_named_once(tmp_path, capsys):
    path = tmp_path / "typo_key.toml"
    path.write_text(MINIMAL + "[controller]\nk_epp = 1.0\n")
    assert main(["run", str(path), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("typo_key.toml") == 1
    assert "unknown key(s) ['k_epp'] in [controller]" in err


@pytest.mark.parametrize(
    "payload",
    [
        MINIMAL.encode("utf-16"),
        b"\x00\x01\xfe\xff binary \x80\x81",
        "dt = 0.01 # é".encode("latin-1"),
    ],
    ids=["utf16", "binary", "latin1"],
)
def test_a_file_that_is_not_utf8_exits_2_naming_it(tmp_path, payload, capsys):
    path = tmp_path / "encoded.toml"
    path.write_bytes(payload)
    assert main(["run", str(path), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: not UTF-8 text" in err
    assert "Traceback" not in err


def test_dt_above_the_damper_bound_exits_2(capsys):
    # default radii: r_inf/(3·ξ) = 0.1/(3·0.5) s = 66.7 ms (docs/theory.md)
    assert main(["run", "example1_equal", "--dt", "0.07", "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "dt = 0.07 s" in err and "66.7 ms" in err


def test_too_many_ticks_are_refused_before_the_run(capsys):
    # 5 s at 1 µs: 5 000 001 ticks, above --max-ticks 10**6; refused without simulating
    argv = ["run", "example1_equal", "--dt", "1e-6", "--max-ticks", "1000000", "--quiet"]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "5000001 ticks, more than the limit of 1000000" in err
    assert main(["run", "example1_equal", "--dt", "0.01", "--max-ticks", "501", "--quiet"]) == 0


def test_a_log_over_the_memory_limit_is_refused_after_one_tick():
    """The log is allocated for every tick at the first one: its size is known and bounded."""
    scenario = mmqp.load_scenario("example1_equal").with_dt(0.01)  # 501 ticks, ~0.2 MB
    with pytest.raises(mmqp.InvalidInputError, match=r"log of 501 ticks would take 0\.\d MB"):
        mmqp.simulate(scenario, max_log_bytes=10_000)
    log = mmqp.simulate(scenario, max_log_bytes=10**6).log
    assert log["u"].shape == (501, 8) and np.isfinite(log["u"]).all()
    from mmqp.simulation import RunLog

    small = RunLog(3)
    for k, value in enumerate((0, 0.5, 1.25)):  # an int first must not truncate what follows
        small.record(k, a_v=value, zone=k + 1)
    np.testing.assert_array_equal(small.arrays["a_v"], [0.0, 0.5, 1.25])
    assert small.arrays["zone"].dtype == np.int64


def test_an_unreachable_start_pose_exits_2(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text(
        MINIMAL.replace(
            "[start]\nposition = [0.5, 0.0, 1.1]", "[start]\nposition = [3.0, 0.0, 1.1]"
        )
    )
    assert main(["run", str(path), "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "start pose" in err and "out of reach" in err


def test_a_missing_imageio_exits_3_before_the_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio", None)  # `import imageio` now fails
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    argv = ["render", "example1_equal", str(tmp_path / "x.mp4"), "--quiet"]
    assert main(argv) == EXIT_ENVIRONMENT
    err = capsys.readouterr().err
    assert "imageio" in err and "pip install" in err
    assert not (tmp_path / "x.mp4").exists()


def test_a_disabled_renderer_exits_3(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MUJOCO_GL", "disable")
    argv = ["run", "example1_equal", "--video", str(tmp_path / "x.mp4"), "--quiet"]
    assert main(argv) == EXIT_ENVIRONMENT
    assert "MUJOCO_GL=disable disables rendering" in capsys.readouterr().err


def test_list_json(capsys):
    assert main(["list", "--json", "--quiet"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out) == {"scenarios": list_scenarios()}


@pytest.mark.parametrize("command", ["list", "run", "render", "view", "compare", "bench"])
def test_every_command_takes_json_and_quiet(command):
    from mmqp.cli import build_parser

    positional = {"run": ["s"], "render": ["s", "v.mp4"], "view": ["s"], "compare": ["s"]}
    args = build_parser().parse_args([command, *positional.get(command, []), "--json", "--quiet"])
    assert args.json and args.quiet


def test_run_table_names_solver_and_backend(capsys):
    assert main(["run", "example1_equal", *FAST, "--solver", "qp", "--quiet"]) == EXIT_OK
    assert capsys.readouterr().out.startswith("example1_equal (qp, daqp):")


def test_render_and_view_default_to_the_run_solver():
    from mmqp.cli import DEFAULT_SOLVER, build_parser

    parser = build_parser()
    defaults = {
        parser.parse_args(argv).solver
        for argv in (["run", "s"], ["render", "s", "v.mp4"], ["view", "s"])
    }
    assert defaults == {DEFAULT_SOLVER}


def test_compare_wide_prints_every_column(capsys):
    from mmqp.compare import COLUMNS

    argv = ["compare", "example1_equal", "--solvers", "closed_form", *FAST, "--quiet"]
    assert main([*argv, "--wide"]) == EXIT_OK
    header = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("|"))
    assert len(header.strip("|").split("|")) == len(COLUMNS)


def test_readme_and_getting_started_list_the_same_exit_codes():
    root = Path(__file__).resolve().parent.parent

    def paragraph(path: Path) -> str:
        text = path.read_text(encoding="utf-8")
        start = text.index("Exit codes:")
        end = text.find("\n\n", start)
        return " ".join(text[start : end if end >= 0 else None].split())

    readme = paragraph(root / "README.md")
    assert readme == paragraph(root / "docs" / "getting_started.md")
    for code in (EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_ENVIRONMENT):
        assert f" {code} " in f" {readme}", code


def test_a_log_row_holds_the_tick_values_in_the_order_of_the_float_keys():
    """simulate's row kernel writes each float key's values as they are (ee_pose: the pose's
    vector, base_pose: q's first three, margin: distance − r_min as numpy subtracts), in the
    order of FLOAT_LOG_KEYS; a row that does not fit them is refused."""
    from mmqp.geometry.rotations import pose_to_vector, vector_to_pose
    from mmqp.simulation import FLOAT_LOG_KEYS, _log_row

    rng = np.random.default_rng(3)
    for n in (0, 1, 3):
        q, u, T = rng.normal(size=9), rng.normal(size=8), vector_to_pose(rng.normal(size=6))
        obstacles, p_r, ev = rng.normal(size=(n, 3)), rng.normal(size=3), rng.normal(size=6)
        distance, r_min = rng.normal(size=n + 1), rng.normal(size=n + 1)
        s = rng.normal(size=11).tolist()
        values = {"t": s[0], "q": q, "u": u, "ee_pose": pose_to_vector(T), "base_pose": q[:3]}
        values.update(zip(FLOAT_LOG_KEYS[5:13], s[1:9], strict=True))
        values.update(obstacles=obstacles, p_r=p_r, ee_velocity=ev, tick_us=s[9])
        values.update(lateral_residual=s[10], margin=distance - r_min, obstacle_r_min=r_min)
        values["damper_slack"] = 0.25
        expected = np.concatenate([np.ravel(values[key]) for key in FLOAT_LOG_KEYS])
        row = np.empty(expected.size)
        args = (s[0], q, u, T, *s[1:9], obstacles, p_r, ev, s[9], s[10], distance, r_min, 0.25)
        _log_row(row, *args)
        assert row.tobytes() == expected.tobytes()
        with pytest.raises(ValueError):
            _log_row(np.empty(expected.size + 1), *args)
