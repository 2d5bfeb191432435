"""Sweep specs: a TOML file of scenes, solvers, backends and a parameter grid, expanded into runs."""

from __future__ import annotations

import dataclasses
import glob
import itertools
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..control.backends import check_backend
from ..controller import SOLVERS
from ..errors import InvalidInputError, MmqpError, ScenarioError, unknown_name
from ..params import Params
from ..scenario import Scenario, load_scenario

_TOP_KEYS = {
    "description",
    "scenes",
    "solvers",
    "backends",
    "grid",
    "generate",
    "override",
    "time_limit_s",
}
_GENERATE_KEYS = {"family", "count", "seed"}
#: Keys of [grid] and [override] that are not controller parameters: the scenario's own.
SCENARIO_KEYS = ("duration", "dt")
_PARAM_TYPES = {f.name: f.type for f in dataclasses.fields(Params)}
#: Default per-run time limit in [s].
DEFAULT_TIME_LIMIT_S = 600.0


@dataclass(frozen=True)
class Generate:
    """One ``[[generate]]`` table: ``count`` scenes of ``family`` from the stress-scene generator."""

    family: str
    count: int
    seed: int


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep spec (see docs/sweeps.md for the TOML keys).

    Attributes:
        path: The spec file; relative scene paths and globs are relative to its folder.
        scenes: Scene entries as written: shipped names, paths or globs.
        solvers: Tick solvers.
        backends: QP backends; ``closed_form`` runs once, with the first.
        grid: Parameter → values; every combination is run.
        generate: Generated scene families.
        override: Parameter → one value, applied to every scene before the grid.
        time_limit_s: Wall-time limit of one run in [s]; a run over it is stopped.
    """

    path: Path
    scenes: tuple[str, ...] = ()
    solvers: tuple[str, ...] = ("closed_form",)
    backends: tuple[str, ...] = ("daqp",)
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    generate: tuple[Generate, ...] = ()
    override: dict[str, Any] = field(default_factory=dict)
    time_limit_s: float = DEFAULT_TIME_LIMIT_S


@dataclass(frozen=True)
class SceneCase:
    """One scene of a sweep: its label, its scenario and, when generated, its family and flags."""

    label: str
    scenario: Scenario
    family: str = ""
    avoidable: bool | None = None
    target_blocked: bool | None = None


@dataclass(frozen=True)
class RunTask:
    """One run of a sweep: everything a worker needs, and the row columns that name it.

    Attributes:
        key: The run key (unique in a sweep; a resumed sweep skips the keys it has).
        scenario: The scenario with the grid values applied.
        solver: Tick solver.
        backend: QP backend.
        labels: The row's naming columns: scene, family, avoidable, target_blocked, grid_*.
        log_dir: Folder for the run's ``Result.save``, or None to keep no log.
    """

    key: str
    scenario: Scenario
    solver: str
    backend: str
    labels: dict[str, Any]
    log_dir: str | None = None


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec TOML file.

    Raises:
        InvalidInputError: for a missing file, malformed TOML, an unknown key, an unknown
            solver, backend or parameter, or a value of the wrong type (the message names it).
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"sweep spec '{path}' is not a file")
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"{path}: not valid TOML: {exc}") from exc
    extra = set(raw) - _TOP_KEYS
    if extra:
        raise InvalidInputError(
            f"{path}: unknown key(s) {sorted(extra)}; allowed keys: {sorted(_TOP_KEYS)}"
        )
    solvers = _names(raw, "solvers", ["closed_form"], path)
    for solver in solvers:
        if solver not in SOLVERS:
            raise unknown_name("solver", solver, SOLVERS)
    backends = _names(raw, "backends", ["daqp"], path)
    for backend in backends:
        check_backend(backend)
    grid = _table(raw, "grid", path)
    override = _table(raw, "override", path)
    spec = SweepSpec(
        path=path,
        scenes=tuple(_names(raw, "scenes", [], path)),
        solvers=tuple(dict.fromkeys(solvers)),
        backends=tuple(dict.fromkeys(backends)),
        grid={key: _grid_values(key, values, path) for key, values in grid.items()},
        generate=_generate(raw.get("generate", []), path),
        override={
            key: _value(key, value, f"override.{key}", path) for key, value in override.items()
        },
        time_limit_s=_positive(raw.get("time_limit_s", DEFAULT_TIME_LIMIT_S), "time_limit_s", path),
    )
    if not spec.scenes and not spec.generate:
        raise InvalidInputError(f"{path}: give scenes = [...] or at least one [[generate]] table")
    return spec


def _names(raw: dict[str, Any], key: str, default: list[str], path: Path) -> list[str]:
    value = raw.get(key, default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise InvalidInputError(f"{path}: {key} must be a list of names, got {value!r}")
    if key != "scenes" and not value:
        raise InvalidInputError(f"{path}: {key} must name at least one, got []")
    return value


def _table(raw: dict[str, Any], key: str, path: Path) -> dict[str, Any]:
    table = raw.get(key, {})
    if not isinstance(table, dict):
        raise InvalidInputError(f"{path}: [{key}] must be a table of key = value")
    return table


def _positive(value: Any, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise InvalidInputError(f"{path}: {key} must be a number > 0 (s), got {value!r}")
    return float(value)


def _value(key: str, value: Any, where: str, path: Path) -> Any:
    """A grid or override value, checked against the type of the parameter it sets."""
    if key in SCENARIO_KEYS:
        return _positive(value, where, path)
    if key not in _PARAM_TYPES:
        allowed = sorted([*SCENARIO_KEYS, *_PARAM_TYPES])
        raise InvalidInputError(
            f"{path}: '{key}' is not a controller parameter (mmqp.Params field) nor a scenario "
            f"key; allowed keys: {allowed}"
        )
    kind = _PARAM_TYPES[key]
    if kind in ("bool", bool):
        if not isinstance(value, bool):
            raise InvalidInputError(f"{path}: {where} must be true or false, got {value!r}")
        return value
    if kind in ("str", str):
        if not isinstance(value, str):
            raise InvalidInputError(f"{path}: {where} must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInputError(f"{path}: {where} must be a number, got {value!r}")
    return float(value)


def _grid_values(key: str, values: Any, path: Path) -> tuple[Any, ...]:
    if not isinstance(values, list) or not values:
        raise InvalidInputError(
            f"{path}: grid.{key} must be a non-empty list of values, got {values!r}"
        )
    checked = [_value(key, v, f"grid.{key}", path) for v in values]
    return tuple(dict.fromkeys(checked))


def _generate(tables: Any, path: Path) -> tuple[Generate, ...]:
    if not isinstance(tables, list):
        raise InvalidInputError(f"{path}: generate must be an array of tables [[generate]]")
    out = []
    for i, table in enumerate(tables):
        where = f"generate[{i}]"
        if not isinstance(table, dict) or set(table) - _GENERATE_KEYS or "family" not in table:
            raise InvalidInputError(
                f"{path}: {where} must be a table with family (and count, seed); allowed keys: "
                f"{sorted(_GENERATE_KEYS)}, got {table!r}"
            )
        count, seed = table.get("count", 1), table.get("seed", 0)
        for name, number, low in (("count", count, 1), ("seed", seed, 0)):
            if isinstance(number, bool) or not isinstance(number, int) or number < low:
                raise InvalidInputError(
                    f"{path}: {where}.{name} must be an integer >= {low}, got {number!r}"
                )
        out.append(Generate(str(table["family"]), count, seed))
    if len(set(out)) < len(out):
        raise InvalidInputError(f"{path}: the same [[generate]] table is given twice")
    return tuple(out)


# ------------------------------------------------------------------------ scenes and runs
def scene_cases(spec: SweepSpec) -> list[SceneCase]:
    """The spec's scenes, loaded: files, names and globs first, then the generated ones.

    Raises:
        InvalidInputError: for a glob that matches nothing, or two different scenes with the
            same label.
        ScenarioError, UnknownNameError: for a malformed file or an unknown name.
    """
    cases: dict[str, SceneCase] = {}
    sources: dict[str, str] = {}
    for entry in spec.scenes:
        for source in _scene_sources(entry, spec.path.parent):
            scenario = load_scenario(source)
            _add(cases, sources, SceneCase(scenario.name, scenario), str(source), spec.path)
    for gen in spec.generate:
        for i, scene in enumerate(_generated(gen)):
            case = SceneCase(
                f"{gen.family}_s{gen.seed}_{i:04d}",
                scene.scenario,
                gen.family,
                bool(scene.avoidable),
                bool(scene.target_blocked),
            )
            _add(cases, sources, case, f"generate {gen}", spec.path)
    return list(cases.values())


def _scene_sources(entry: str, base: Path) -> list[str | Path]:
    """A scenes entry as files (a glob's matches, sorted) or as a shipped name."""
    full = os.path.join(base, os.path.expanduser(entry))
    if any(c in entry for c in "*?["):
        matches = sorted(glob.glob(full, recursive=True))
        if not matches:
            raise InvalidInputError(f"scenes entry '{entry}' matches no file under '{base}'")
        return [Path(m).resolve() for m in matches]
    if Path(full).is_file():
        return [Path(full).resolve()]
    return [entry]  # a shipped name; load_scenario lists the names if it is none


def _add(
    cases: dict[str, SceneCase],
    sources: dict[str, str],
    case: SceneCase,
    source: str,
    path: Path,
) -> None:
    label = case.label
    if label in cases:
        if sources[label] == source:
            return  # the same file through two entries
        raise InvalidInputError(
            f"{path}: two scenes are both named '{label}' ({sources[label]} and {source}); "
            "rename one file"
        )
    cases[label], sources[label] = case, source


def _generated(gen: Generate) -> list[Any]:
    try:
        from ..scenes import generate
    except ImportError as exc:  # the generator ships with the stress suite
        raise MmqpError(f"[[generate]] needs mmqp.scenes.generate, not importable: {exc}") from exc
    return list(generate(gen.family, gen.count, gen.seed))


def apply(scenario: Scenario, values: dict[str, Any]) -> Scenario:
    """``scenario`` with ``values`` set: ``duration``/``dt`` on the scenario, the rest on its params.

    Raises:
        InvalidInputError: for values the scenario or :class:`~mmqp.Params` rejects.
    """
    own = {k: v for k, v in values.items() if k in SCENARIO_KEYS}
    params = {k: v for k, v in values.items() if k not in SCENARIO_KEYS}
    try:
        if "duration" in own:
            scenario = dataclasses.replace(scenario, duration=own["duration"])
            if scenario.dt > scenario.duration:
                raise ScenarioError(
                    f"duration = {scenario.duration} s is shorter than dt = {scenario.dt} s"
                )
        if "dt" in own:
            scenario = scenario.with_dt(own["dt"])
        if params:
            new = dataclasses.replace(scenario.params, **params)
            scenario = dataclasses.replace(scenario, params=new)
    except (InvalidInputError, ScenarioError) as exc:
        raise InvalidInputError(f"scene '{scenario.name}' with {values}: {exc}") from exc
    return scenario


def grid_points(grid: dict[str, tuple[Any, ...]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, the first key varying slowest ([{}] if none)."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


def format_value(value: Any) -> str:
    """A grid value as written in a run key: ``true``/``false``, a float's repr, a string."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def run_key(scene: str, solver: str, backend: str, values: dict[str, Any]) -> str:
    """The run key: ``scene/solver/backend`` then ``key=value`` for each grid and override value."""
    parts = [scene, solver, backend, *(f"{k}={format_value(v)}" for k, v in values.items())]
    return "/".join(parts)


def folder_name(key: str) -> str:
    """A run key as one folder name (``/`` → ``__``, other unsafe characters → ``_``)."""
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", key.replace("/", "__"))


def expand(spec: SweepSpec, log_root: Path | None = None) -> list[RunTask]:
    """Every run of the spec: scene × grid point × solver × backend (closed_form: one backend).

    Args:
        spec: The spec.
        log_root: Folder under which each run's log is kept (``<log_root>/<run key>/``), or None.
    """
    tasks = []
    for case in scene_cases(spec):
        base = apply(case.scenario, spec.override) if spec.override else case.scenario
        for point in grid_points(spec.grid):
            scenario = apply(base, point)
            labels = {
                "scene": case.label,
                "family": case.family,
                "avoidable": case.avoidable,
                "target_blocked": case.target_blocked,
                **{f"grid_{k}": v for k, v in point.items()},
            }
            for solver in spec.solvers:
                backends = spec.backends[:1] if solver == "closed_form" else spec.backends
                for backend in backends:
                    key = run_key(case.label, solver, backend, {**spec.override, **point})
                    log_dir = str(log_root / folder_name(key)) if log_root else None
                    labels_run = {**labels, "solver": solver, "backend": backend}
                    tasks.append(RunTask(key, scenario, solver, backend, labels_run, log_dir))
    return tasks
