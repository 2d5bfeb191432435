"""The ``mmqp`` command line, in process (``mmqp.cli.main``) and once through the entry point."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mmqp.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main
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
    assert (EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT) == (0, 1, 2)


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


def test_run_json_prints_one_object(capsys):
    assert main(["run", "example1_equal", "--json", "--quiet"]) == EXIT_OK  # default dt = 2 ms
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1
    payload = json.loads(lines[0])
    assert payload["scenario"] == "example1_equal"
    assert payload["solver"] == "closed_form"
    for metric in METRICS:
        assert metric in payload, metric
        assert np.isfinite(payload[metric]), metric
    assert payload["ticks"] == 2501
    assert payload["stop_ticks"] == 0
    assert payload["files"] == []
    assert "%" not in captured.err  # --json implies no progress bar


def test_run_table_output(capsys):
    assert main(["run", "example1_equal", *FAST, "--quiet"]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.startswith("example1_equal (closed_form):")
    for metric in METRICS:
        assert metric in out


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
    assert saved["scenario"] == "example1_equal"
    assert saved["metrics"]["ticks"] == 501
    with np.load(out_dir / "log.npz") as log:
        assert log["u"].shape == (501, 8)
        assert log["t"][-1] == pytest.approx(5.0, abs=1e-12)
    out = capsys.readouterr().out
    for name in ("metrics.json", "log.npz", *FIGURES):
        assert f"wrote {out_dir / name}" in out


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
        assert payload["stop_ticks"] == 0
        margin = payload["min_margin_to_r_min"]  # null (JSON) without obstacles
        assert margin is None or margin >= 0.0


def test_run_toml_path(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(MINIMAL)
    assert main(["run", str(path), "--json", "--quiet"]) == EXIT_OK
    payload = json.loads(capsys.readouterr().out)
    assert payload["scenario"] == "mine"
    assert payload["ticks"] == 101


def test_run_with_stops_exits_1(tmp_path, capsys):
    """An obstacle parked on the tool: every tick stops, the run counts as failed."""
    path = tmp_path / "blocked.toml"
    path.write_text(MINIMAL + "[[obstacles]]\nstart = [0.5, 0.0, 1.1]\n")
    assert main(["run", str(path), "--json", "--quiet"]) == EXIT_FAILED
    payload = json.loads(capsys.readouterr().out)
    assert payload["stop_ticks"] == payload["ticks"]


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
    assert out.count("| qp_equivalent | daqp |") == 1
    assert out.count("| qp | quadprog |") == 1
    for name in ("compare.md", "compare.csv", "compare.png"):
        assert (tmp_path / name).stat().st_size > 0
    csv_lines = (tmp_path / "compare.csv").read_text().strip().splitlines()
    assert len(csv_lines) == 1 + 5  # header + closed form + 2 solvers x 2 backends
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
    assert rows[0]["deviation_from_closed_form"] == 0.0
    assert rows[1]["limit_violations"] == 0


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


def test_bench_table_names_the_yardstick_and_the_budget(capsys):
    assert main(["bench", "example1_equal", "--solvers", "qp", *FAST, "--repeat", "1"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "solve_ik" in out and "ratio" in out
    assert "budget: ratio ≤ 1.25" in out


def test_bench_rejects_a_repeat_below_one(capsys):
    assert main(["bench", "example1_equal", "--repeat", "0"]) == EXIT_BAD_INPUT
    assert "--repeat must be an integer >= 1, got 0" in capsys.readouterr().err


def test_view_without_display_points_to_video(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "example1_equal"]) == EXIT_FAILED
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
    assert json.loads(capsys.readouterr().out)["video"] == str(video)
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
