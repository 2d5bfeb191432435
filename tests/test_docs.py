"""The documentation: the Sphinx site builds warning-free, its references are complete, and the
"Your own robot" example runs end to end."""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from sphinx.cmd.build import build_main

import mmqp
import mmqp.geometry
import mmqp.plots
import mmqp.tasks
from mmqp.cli import build_parser

# Sphinx's and MyST's own deprecation notices about each other's internals are not ours.
pytestmark = pytest.mark.filterwarnings(
    "ignore::DeprecationWarning:(sphinx|myst_parser|docutils)",
    "ignore::PendingDeprecationWarning:(sphinx|myst_parser|docutils)",
)

DOCS = Path(__file__).resolve().parents[1] / "docs"
EXAMPLE = DOCS / "examples" / "own_robot.py"
EXTRA_TERMS = DOCS / "examples" / "extra_terms.py"


def _load_cli_reference() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "make_cli_reference", DOCS / "make_cli_reference.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    """Build the HTML site once, as CI does (warnings are errors): exit status and folder.

    The build runs on a copy of docs/ (its conf.py regenerates cli.md), so that the test suite
    leaves the tracked files as they are.
    """
    source = tmp_path_factory.mktemp("docs") / "docs"
    shutil.copytree(DOCS, source, ignore=shutil.ignore_patterns("_build", "__pycache__"))
    out = tmp_path_factory.mktemp("html")
    status = build_main(["-W", "--keep-going", "-q", "-b", "html", str(source), str(out)])
    return status, out


@pytest.fixture(scope="module")
def html(build: tuple[int, Path]) -> Path:
    """The built site (pages are written even when the build warned)."""
    return build[1]


def test_docs_build_without_warnings(build: tuple[int, Path]) -> None:
    status, html = build
    assert status == 0, "the Sphinx build failed or warned: the warnings are in the stderr above"
    pages = ("index", "getting_started", "theory", "scenarios", "own_robot", "extending", "api")
    for page in (*pages, "cli"):
        assert (html / f"{page}.html").is_file(), page
    # Relative Markdown links between the pages became links to the HTML pages.
    assert 'href="theory.html"' in (html / "getting_started.html").read_text(encoding="utf-8")


def test_api_page_documents_every_public_name(html: Path) -> None:
    page = (html / "api.html").read_text(encoding="utf-8")
    missing = [name for name in mmqp.__all__ if f'id="mmqp.{name}"' not in page]
    assert not missing, f"add these to docs/api.md: {missing}"
    for module in (mmqp.tasks, mmqp.geometry, mmqp.plots):
        names = [
            n for n in module.__all__ if n != "BaseGeometry"
        ]  # documented as mmqp.BaseGeometry
        missing = [n for n in names if f'id="{module.__name__}.{n}"' not in page]
        assert not missing, f"{module.__name__}: not in the API page: {missing}"


def test_cli_reference_covers_every_subcommand(html: Path) -> None:
    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    reference = _load_cli_reference()
    assert text == reference.render(), "docs/cli.md is not what build_parser() renders"
    names = list(reference.subcommands(build_parser()))
    assert {"list", "run", "bench"} <= set(names)
    for name in names:
        assert f"## `mmqp {name}`" in text
        assert f"usage: mmqp {name}" in text
    page = (html / "cli.html").read_text(encoding="utf-8")
    assert all(f'id="mmqp-{name}"' in page for name in names)


def _metrics(output: str, solver: str) -> dict[str, float]:
    block = output.split(f"({solver}):\n", 1)[1].split("\n\n", 1)[0]
    return {key: float(value) for key, value in re.findall(r"^\s+(\w+)\s+(\S+)$", block, re.M)}


def test_own_robot_example_runs(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "nq = 10" in proc.stdout and "nu = 9" in proc.stdout
    for solver in ("closed_form", "qp"):
        metrics = _metrics(proc.stdout, solver)
        assert metrics["stop_ticks"] == 0, solver
        assert metrics["final_position_error"] < 0.05, solver  # [m]
        assert metrics["zone_sequence"] == 123, solver
    # The qp mode keeps out of every obstacle's r_min; the paper's law comes 2 mm inside the
    # crossing obstacle's (its verdict says so, and the page shows it).
    assert _metrics(proc.stdout, "qp")["min_margin_to_r_min"] > 0.0
    assert "failed: entered r_min" in proc.stdout


def test_extra_terms_example_runs(tmp_path: Path) -> None:
    """docs/examples/extra_terms.py: the user's equality holds, the posture task acts."""
    proc = subprocess.run(
        [sys.executable, str(EXTRA_TERMS)],
        cwd=tmp_path,
        env={**os.environ, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "equality   ToolHeightHeld         rows 0:1" in proc.stdout
    assert "cost       PostureTask" in proc.stdout


def test_readme_python_example_runs():
    """The README's Python example, verbatim, runs and prints the robot's sizes first."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == "9 8"


def test_own_scene_example_runs(tmp_path: Path) -> None:
    """docs/examples/own_scene.py: a scene file and a camera's cloud, r_min kept throughout."""
    proc = subprocess.run(
        [sys.executable, str(DOCS / "examples" / "own_scene.py")],
        cwd=tmp_path,
        env={**os.environ, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "scene: 4 geoms" in proc.stdout
    margin = float(re.search(r"least margin to r_min: (\S+) mm", proc.stdout).group(1))
    assert margin > 0.0
