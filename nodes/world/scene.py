"""Scene files: parse and validate the TOML scene of DESIGN 3.1 into frozen dataclasses.

The parsed scene is also what the ``/scene`` topic carries, as the plain dict of
:func:`scene_to_dict`; :func:`scene_from_dict` validates such a dict with the same rules. The
shipped scenes live in the launch folder (``launch/scenes/*.toml``), which nodes read as package
data, never as code.
"""

from __future__ import annotations

import importlib.resources
import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from liquidlab.nodes.chem.optics import Optics
from liquidlab.nodes.chem.speciation import Speciation
from liquidlab.nodes.chem.species import ChemistryError, dissolved, table


class SceneError(ValueError):
    """A bad scene: names the file (or message), the field path and the reason."""

    def __init__(self, path: str, field: str, reason: str) -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: {field}: {reason}")


@dataclass(frozen=True)
class WorldSpec:
    """World constants: tick rate (Hz), gravity (m/s^2 along -y), floor height (m), and the air's
    push on a particle in flight (``air_spread``: the standard deviation, m/s^2 per axis, of a
    random acceleration drawn anew each tick from the seeded generator; the seed's R_i(t),
    eq. 2.1; 0: none)."""

    rate_hz: float = 120.0
    gravity: float = 9.81
    floor_y: float = 0.0
    particles_per_ml: float = 10.0
    seed: int = 1
    air_spread: float = 0.0


@dataclass(frozen=True)
class ColourSpec:
    """Colour grid: spacing d (m), stacked layers, diffusion D (m^2/s), and how the liquid's
    sides are coloured: "dcs" (the seed's buffer; ``true`` in a file), "volume" (a voxel field,
    DESIGN 4.3, of spacing ``volume_spacing``, 0 for d) or "" (none; ``false`` in a file)."""

    grid_spacing: float = 0.003
    layers: int = 3
    diffusion: float = 1.0e-4
    sides: str = "dcs"
    volume_spacing: float = 0.0

    @property
    def voxel(self) -> float:
        """The volume field's spacing (m)."""
        return self.volume_spacing or self.grid_spacing


@dataclass(frozen=True)
class ContainerSpec:
    """One container; lengths in metres, angles in degrees, volume in millilitres."""

    name: str
    role: str = "fixed"
    shape: str = "prism"
    sides: int = 8
    radius: float = 0.05
    top_radius: float = 0.05
    size: tuple[float, float] = (0.1, 0.1)
    vertices: tuple[tuple[float, float, float], ...] = ()
    height: float = 0.1
    thickness: float = 0.004
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tilt_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    volume_ml: float = 0.0
    colour: tuple[float, float, float, float] = (0.75, 0.85, 1.0, 1.0)
    transparent: bool = True
    solution: str = ""  # a [[solution]]'s name: then ``colour`` is the solution's (DESIGN 9.1)


@dataclass(frozen=True)
class FaucetSpec:
    """A faucet: world position (m), flow (mL/s), colour, initial velocity (m/s), jitter (m)."""

    name: str
    position: tuple[float, float, float] = (0.0, 0.5, 0.0)
    rate_ml_per_s: float = 120.0
    colour: tuple[float, float, float, float] = (0.9, 0.1, 0.1, 1.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    spread: float = 0.002
    solution: str = ""  # as a container's


@dataclass(frozen=True)
class ChemistrySpec:
    """Chemistry constants: temperature (°C) for Kw, optical path (cm) of the colour (DESIGN 9)."""

    temperature_c: float = 25.0
    path_cm: float = 1.0


@dataclass(frozen=True)
class SolutionSpec:
    """A named solution: the table's species it holds, mol/L (a mixture expanded)."""

    name: str
    species: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class SceneSpec:
    """A whole scene; ``path`` is the file it came from (or ``"<message>"``)."""

    world: WorldSpec
    colour: ColourSpec
    containers: tuple[ContainerSpec, ...]
    faucets: tuple[FaucetSpec, ...]
    path: str = "<message>"
    chemistry: ChemistrySpec = ChemistrySpec()
    solutions: tuple[SolutionSpec, ...] = ()
    demo: str = ""  # the keyframe script the lab's script input plays, relative to the scene file


ROLES = ("fixed", "held")
SHAPES = ("prism", "frustum", "box", "hull")
SIDE_MODES = ("dcs", "volume", "")  # "": no side colour


def load_scene(path: str | Path) -> SceneSpec:
    """Read and validate a scene file.

    A relative ``launch/...`` path missing from the current directory is read from the
    installed ``liquidlab.launch`` folder, so the nodes' default ``launch/scenes/lab.toml``
    works from any directory.

    Raises
    ------
    SceneError
        Naming the file, the field path (like ``container[1].radius``) and the reason.
    """
    path = _shipped(Path(path))
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SceneError(str(path), "<file>", f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), "<toml>", f"not valid TOML: {exc}") from None
    scene = scene_from_dict(data, source=str(path))
    if scene.demo and not demo_path(scene).is_file():
        raise SceneError(str(path), "demo", f"no script {str(demo_path(scene))!r} (a path relative to the scene file)")
    return scene


def demo_path(scene: SceneSpec) -> Path:
    """The scene's demo script (``demo``), found relative to its file."""
    return Path(scene.path).parent / scene.demo


def _shipped(path: Path) -> Path:
    """``path``, or for a ``launch/...`` path missing here the file of the installed package."""
    if path.is_absolute() or path.parts[:1] != ("launch",) or path.exists():
        return path
    installed = Path(str(importlib.resources.files("liquidlab.launch").joinpath(*path.parts[1:])))
    return installed if installed.exists() else path


def scene_from_dict(d: Any, source: str = "<message>") -> SceneSpec:
    """Validate a plain dict (parsed TOML or a ``/scene`` message) into a :class:`SceneSpec`."""
    p = _Parser(source)
    if not isinstance(d, dict):
        raise SceneError(source, "<root>", f"expected a table, got {type(d).__name__}")
    # A file spells the arrays of tables [[container]] and [[faucet]]; the /scene message
    # (scene_to_dict) spells them "containers" and "faucets" (DESIGN 2.3). Either is accepted.
    sections = ("world", "colour", "container", "faucet", "containers", "faucets", "path", "chemistry", "demo")
    p.no_unknown(d, (*sections, "solution", "solutions"), "<root>")
    world = p.section(WorldSpec, d.get("world", {}), "world", _WORLD_RULES)
    colour = p.section(ColourSpec, d.get("colour", {}), "colour", _COLOUR_RULES)
    containers = tuple(
        p.container(c, f"container[{i}]") for i, c in enumerate(p.table_list(d, "container", "containers"))
    )
    faucets = tuple(
        p.section(FaucetSpec, f, f"faucet[{i}]", _FAUCET_RULES)
        for i, f in enumerate(p.table_list(d, "faucet", "faucets"))
    )
    p.unique_names(containers, "container")
    p.unique_names(faucets, "faucet")
    path = p.value(d.get("path", source), "path", "str", None)
    chemistry = p.section(ChemistrySpec, d.get("chemistry", {}), "chemistry", _CHEMISTRY_RULES)
    solutions = tuple(p.solution(s, f"solution[{i}]") for i, s in enumerate(p.table_list(d, "solution", "solutions")))
    p.unique_names(solutions, "solution")
    containers = p.solution_colours(d, "container", containers, solutions, chemistry)
    faucets = p.solution_colours(d, "faucet", faucets, solutions, chemistry)
    demo = p.value(d.get("demo", ""), "demo", "str", None)
    scene = SceneSpec(world, colour, containers, faucets, path, chemistry, solutions, demo)
    for i, c in enumerate(containers):
        _check_capacity(source, f"container[{i}]", c)
    return scene


def scene_from_message(fields: dict) -> SceneSpec:
    """The scene a ``/scene`` message carries, from its fields as plain values (header ignored)."""
    return scene_from_dict({k: v for k, v in fields.items() if k != "header"}, source="/scene")


def scene_to_dict(s: SceneSpec) -> dict:
    """The scene as plain lists, floats, ints, bools and strings (msgpack/JSON-able).

    Keys: ``world``, ``colour``, ``containers``, ``faucets`` (DESIGN 2.3), ``path``,
    ``chemistry`` and ``solutions`` (DESIGN 9.1), and ``demo``. A container or faucet of a solution has no
    ``colour``: it is the solution's, made again from it when the dict is read.
    """

    def plain(obj: Any) -> Any:
        if isinstance(obj, (tuple, list)):
            return [plain(x) for x in obj]
        if isinstance(obj, dict):
            return {k: plain(v) for k, v in obj.items()}
        return obj

    return {
        "world": plain(asdict(s.world)),
        "colour": plain(asdict(s.colour)),
        "containers": [_painted(plain(asdict(c))) for c in s.containers],
        "faucets": [_painted(plain(asdict(f))) for f in s.faucets],
        "path": s.path,
        "chemistry": plain(asdict(s.chemistry)),
        "solutions": [{"name": x.name, "species": dict(x.species)} for x in s.solutions],
        "demo": s.demo,
    }


def _painted(item: dict) -> dict:
    """A container's or faucet's dict, without the colour its solution gives."""
    return {k: v for k, v in item.items() if not (k == "colour" and item.get("solution"))}


# --- validation rules: field -> (kind, check) -------------------------------------------------


def _positive(x: float) -> str | None:
    return None if x > 0 else "must be > 0"


def _non_negative(x: float) -> str | None:
    return None if x >= 0 else "must be >= 0"


def _unit_interval(v: tuple) -> str | None:
    return None if all(0.0 <= x <= 1.0 for x in v) else "components must lie in [0, 1]"


_WORLD_RULES = {
    "rate_hz": ("float", _positive),
    "gravity": ("float", _non_negative),
    "floor_y": ("float", None),
    "particles_per_ml": ("float", _positive),
    "seed": ("int", None),
    "air_spread": ("float", _non_negative),
}
_COLOUR_RULES = {
    "grid_spacing": ("float", _positive),
    "layers": ("int", lambda n: None if n >= 1 else "must be >= 1"),
    "diffusion": ("float", _non_negative),
    "sides": ("sides", None),
    "volume_spacing": ("float", _non_negative),
}
_CONTAINER_RULES = {
    "name": ("str", lambda s: None if s else "must not be empty"),
    "role": ("str", lambda s: None if s in ROLES else f"must be one of {', '.join(ROLES)}"),
    "shape": ("str", lambda s: None if s in SHAPES else f"must be one of {', '.join(SHAPES)}"),
    "sides": ("int", lambda n: None if n >= 3 else "must be >= 3"),
    "radius": ("float", _positive),
    "top_radius": ("float", _positive),
    "size": ("vec2", lambda v: None if min(v) > 0 else "width and depth must be > 0"),
    "vertices": ("points", None),
    "height": ("float", _positive),
    "thickness": ("float", _non_negative),
    "base": ("vec3", None),
    "tilt_deg": ("vec3", None),
    "volume_ml": ("float", _non_negative),
    "colour": ("vec4", _unit_interval),
    "transparent": ("bool", None),
    "solution": ("str", None),
}
_FAUCET_RULES = {
    "name": ("str", lambda s: None if s else "must not be empty"),
    "position": ("vec3", None),
    "rate_ml_per_s": ("float", _non_negative),
    "colour": ("vec4", _unit_interval),
    "velocity": ("vec3", None),
    "spread": ("float", _non_negative),
    "solution": ("str", None),
}
_CHEMISTRY_RULES = {
    "temperature_c": ("float", lambda t: None if 0 <= t <= 60 else "must be 0 to 60 (°C)"),
    "path_cm": ("float", _positive),
}


class _Parser:
    """Validation helpers that know the source name for error messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, field: str, reason: str) -> SceneError:
        return SceneError(self.source, field, reason)

    def no_unknown(self, d: dict, allowed: tuple, where: str) -> None:
        for key in d:
            if key not in allowed:
                raise self.error(
                    f"{where}.{key}" if where != "<root>" else key, f"unknown key (allowed: {', '.join(allowed)})"
                )

    def table_list(self, d: dict, key: str, alias: str) -> list:
        if key in d and alias in d:
            raise self.error(alias, f"give either {key!r} or {alias!r}, not both")
        items = d.get(key, d.get(alias, []))
        if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
            raise self.error(key, f"must be an array of tables ([[{key}]])")
        return items

    def section(self, cls: type, d: Any, where: str, rules: dict) -> Any:
        if not isinstance(d, dict):
            raise self.error(where, f"expected a table, got {type(d).__name__}")
        self.no_unknown(d, tuple(f.name for f in fields(cls)), where)
        required = [f.name for f in fields(cls) if f.name == "name"]
        for key in required:
            if key not in d:
                raise self.error(f"{where}.{key}", "missing (required)")
        values = {k: self.value(v, f"{where}.{k}", *rules[k]) for k, v in d.items()}
        return cls(**values)

    def value(self, v: Any, field: str, kind: str, check: Any) -> Any:
        out = self.convert(v, field, kind)
        reason = check(out) if check else None
        if reason:
            raise self.error(field, f"{reason} (got {v!r})")
        return out

    def convert(self, v: Any, field: str, kind: str) -> Any:
        if kind == "str":
            if not isinstance(v, str):
                raise self.error(field, f"expected a string, got {type(v).__name__}")
            return v
        if kind == "bool":
            if not isinstance(v, bool):
                raise self.error(field, f"expected true or false, got {type(v).__name__}")
            return v
        if kind == "sides":  # true and false as the seed's files have them
            if v is True or v is False:
                return "dcs" if v else ""
            if v not in SIDE_MODES:
                raise self.error(field, f"expected true, false or one of {', '.join(map(repr, SIDE_MODES))}, got {v!r}")
            return v
        if kind == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.error(field, f"expected an integer, got {type(v).__name__}")
            return v
        if kind == "float":
            return self.number(v, field)
        if kind.startswith("vec"):
            return self.vector(v, field, int(kind[3:]))
        if kind == "points":
            if not isinstance(v, list):
                raise self.error(field, f"expected a list of [x, y, z], got {type(v).__name__}")
            return tuple(self.vector(p, f"{field}[{i}]", 3) for i, p in enumerate(v))
        raise AssertionError(kind)

    def number(self, v: Any, field: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(field, f"expected a number, got {type(v).__name__}")
        if not math.isfinite(v):
            raise self.error(field, f"must be finite (got {v!r})")
        return float(v)

    def vector(self, v: Any, field: str, n: int) -> tuple:
        if not isinstance(v, list) or len(v) != n:
            raise self.error(field, f"expected a list of {n} numbers, got {v!r}")
        return tuple(self.number(x, f"{field}[{i}]") for i, x in enumerate(v))

    def container(self, d: dict, where: str) -> ContainerSpec:
        spec = self.section(ContainerSpec, d, where, _CONTAINER_RULES)
        if spec.shape == "hull":
            _check_hull(self, spec, where)
        elif "vertices" in d and spec.vertices:
            raise self.error(f"{where}.vertices", f'only for shape = "hull" (shape is {spec.shape!r})')
        return spec

    def solution(self, d: dict, where: str) -> SolutionSpec:
        self.no_unknown(d, ("name", "species"), where)
        name = self.value(d.get("name"), f"{where}.name", "str", lambda s: None if s else "must not be empty")
        try:
            species = dissolved(f"{where}.species", d.get("species", {}))
        except ChemistryError as exc:
            field, _, reason = str(exc).partition(": ")
            raise self.error(field, reason) from None
        return SolutionSpec(name, tuple(species.items()))

    def solution_colours(self, d: dict, kind: str, items: tuple, solutions: tuple, chemistry: ChemistrySpec) -> tuple:
        """``items`` (containers or faucets), each of a solution given that solution's colour;
        SceneError for a solution not defined, or a colour given as well."""
        named = {s.name: s for s in solutions}
        raw = d.get(kind, d.get(f"{kind}s", []))
        out = []
        for i, item in enumerate(items):
            if not item.solution:
                out.append(item)
                continue
            if item.solution not in named:
                known = ", ".join(named) or "none defined"
                raise self.error(f"{kind}[{i}].solution", f"no [[solution]] named {item.solution!r} ({known})")
            if "colour" in raw[i]:
                raise self.error(f"{kind}[{i}]", "give either colour or solution, not both (a solution has its own)")
            out.append(replace(item, colour=solution_colour(named[item.solution], chemistry)))
        return tuple(out)

    def unique_names(self, items: tuple, kind: str) -> None:
        seen: dict[str, int] = {}
        for i, item in enumerate(items):
            if item.name in seen:
                raise self.error(f"{kind}[{i}].name", f"duplicate name {item.name!r} (also {kind}[{seen[item.name]}])")
            seen[item.name] = i


def solution_colour(solution: SolutionSpec, chemistry: ChemistrySpec) -> tuple[float, float, float, float]:
    """The linear RGBA colour of a solution at its own equilibrium, through `chemistry.path_cm`
    (opaque: what is dissolved tints the liquid, it does not make it clear)."""
    species = [table().species[key] for key, _ in solution.species]
    totals = np.array([[c for _, c in solution.species]])
    speciation = Speciation(species, chemistry.temperature_c)
    rgb = Optics(species, chemistry.path_cm).rgb(speciation.forms(totals, speciation.solve(totals)))[0]
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _check_hull(p: _Parser, spec: ContainerSpec, where: str) -> None:
    """A hull must be a convex, non-flat point set whose top vertices form a face (the mouth)."""
    # Imported here: scene parsing of the other shapes needs no numpy or scipy.
    from liquidlab.nodes.world.geometry import HullError, hull_faces

    try:
        hull_faces(spec.vertices)
    except HullError as exc:
        raise p.error(f"{where}.vertices", str(exc)) from None


def _check_capacity(source: str, where: str, spec: ContainerSpec) -> None:
    """The initial volume must fit below the outflow point at the initial tilt."""
    from liquidlab.nodes.world.geometry import capacity_of

    cap_ml = capacity_of(spec) * 1e6
    if spec.volume_ml > cap_ml * (1 + 1e-9):
        raise SceneError(
            source,
            f"{where}.volume_ml",
            f"{spec.volume_ml:g} mL exceeds the capacity {cap_ml:.6g} mL at tilt {list(spec.tilt_deg)} deg",
        )
