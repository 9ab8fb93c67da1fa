"""Launch descriptions: read a TOML description, check it, and resolve it into a plan to run.

The format (``launch/lab.toml`` is the full example)::

    description = "..."              # optional, shown by --show-args
    hub = true                       # optional; default: start a hub when there is a [[node]]
    [arg.NAME]                       # an argument, set on the command line as NAME:=VALUE
    default = "..."                  # optional (no default: it must be set); text
    choices = ["a", "b"]             # optional
    description = "..."              # optional
    auto = { display = "a", headless = "b" }  # optional: what the value "auto" becomes
                                     # when $DISPLAY is set, and when it is not; or, by the
                                     # value of an argument declared before this one:
    # auto = { render = { headless = "true", window = "false", none = "false" } }
    [[node]]                         # run as `liquidlab run KIND --name NAME ...`
    kind = "liquid"                  # one of NODE_KINDS
    name = "liquid"                  # optional, defaults to kind
    params = { key = "value" }       # strings, numbers, booleans, arrays (sent as JSON text)
    remap = { "/from" = "/to" }
    [[process]]                      # a plain command
    name = "emulator"
    cmd = ["$(python)", "-m", "..."]
    # both kinds of entry also take: env = { VAR = "value" }, required, respawn, respawn_delay,
    # respawn_max_delay, respawn_max_retries, nice (see Supervision), and if = "CONDITION"

Strings in ``params``, ``remap``, ``env`` and ``cmd`` may hold ``$(arg NAME)`` and
``$(python)`` (the running interpreter). A condition is ``ARG == VALUE``, ``ARG != VALUE``,
``ARG in [X, Y]`` or ``ARG not in [X, Y]``, on argument names, with bare or quoted values
(``out != ''``). A string parameter that comes out empty is not passed, so the node keeps its
own default. Start order: the hub, then every ``[[process]]``, then every ``[[node]]``, each
in file order (the runner stops them in reverse). Names are unique among the chosen entries.

:func:`load` checks every field and reports the first problem as a :class:`LaunchError` naming
the file, the field and the reason; :func:`resolve` applies the command-line arguments and
returns a :class:`Plan` of commands. Nothing here starts a process.

Relative paths in node parameters: a string parameter that starts with ``launch/`` and does not
exist from the current directory is taken from the installed ``liquidlab.launch`` folder
instead (so ``launch/scenes/lab.toml`` works from any directory); any other value is passed
as written, and the child, which inherits the launcher's directory, resolves it.
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from liquidlab.nodes import NODES

LAUNCH_DIR = Path(__file__).resolve().parent
CLI_MODULE = "liquidlab.tools.cli"
# The kinds of DESIGN.md 2.1, some not written yet, and whatever else the node table has.
NODE_KINDS = tuple(
    dict.fromkeys(("hub", "liquid", "colour", "render", "tracker", "mouse", "script", "replay", "record", *NODES))
)

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
_PARAM_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*$")
_SUBST = re.compile(r"\$\(([^()]*)\)")
_VALUE = r"'[^']*'|\"[^\"]*\"|[A-Za-z0-9_./:+-]+"
_COMPARE = re.compile(rf"^\s*([A-Za-z][A-Za-z0-9_-]*)\s*(==|!=)\s*({_VALUE})\s*$")
_MEMBER = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_-]*)\s+(not\s+in|in)\s*\[(.*)\]\s*$")
_REQUIRED = object()


class LaunchError(Exception):
    """A launch description, or an argument given for it, is wrong.

    Parameters
    ----------
    path : str or Path
        The description file.
    field : str
        Where in the file, such as ``node[1].respawn_delay`` or ``arg.input``.
    reason : str
        What is wrong, in words.
    """

    def __init__(self, path: str | Path, field: str, reason: str) -> None:
        self.path, self.field, self.reason = str(path), field, reason
        super().__init__(f"{path}: {field}: {reason}")


@dataclass(frozen=True)
class Arg:
    """A declared argument: text, with an optional default and a set of allowed values."""

    name: str
    default: str | None
    description: str
    choices: tuple[str, ...]
    #: (value with a display, value without): what the value "auto" becomes ($DISPLAY set or not)
    auto: tuple[str, str] | None = None
    #: or (an earlier argument, its value -> this one's): what "auto" becomes by that argument
    auto_by: tuple[str, Mapping[str, str]] | None = None


@dataclass(frozen=True)
class Condition:
    """An ``if`` condition: ``a == b``, ``a != b``, ``a in [x, y]`` or ``a not in [x, y]``."""

    arg: str
    op: str
    values: tuple[str, ...]
    text: str

    def holds(self, args: Mapping[str, str]) -> bool:
        """Whether the condition is true for these argument values."""
        inside = args[self.arg] in self.values
        return inside if self.op in ("==", "in") else not inside


ON_FAILURE = "on-failure"
USAGE_EXIT = 2  # bad input: a restart would only repeat the error
CLEAN_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)  # asked to stop, as systemd counts them


def failed(code: int) -> bool:
    """Whether a process that ended with ``code`` (negative: killed by that signal) failed: it
    crashed, was killed (SIGKILL, SIGSEGV, ...) or exited with an error other than bad input."""
    if code < 0:
        return -code not in CLEAN_SIGNALS
    return code not in (0, USAGE_EXIT)


@dataclass(frozen=True)
class Supervision:
    """How the runner runs a process and treats it when it exits.

    ``required``: its exit stops the whole launch. ``respawn``: ``true`` starts it again
    whenever it exits, with any code, while the launch runs; ``"on-failure"`` only when it
    failed (see :func:`failed`), so that a node the user ends (a closed window, the demo's
    last frame) still ends the launch (``required`` applies once retries run out, or to an
    exit that is not a failure).
    ``respawn_delay`` doubles after each respawn up to ``respawn_max_delay``, and returns to
    its start after a run that lasted long enough (the runner's ``stable_s``);
    ``respawn_max_retries`` counts every respawn of the launch, -1 meaning no limit.
    ``nice``: how much lower than the launcher's its scheduling priority is (0-19, as
    nice(1); raising it would need privileges): a process with slack in its deadline (the
    renderer, 16.7 ms a frame for a few ms of work) yields the CPU to short periodic ticks.
    """

    required: bool = False
    respawn: bool | str = False  # or ON_FAILURE
    respawn_delay: float = 0.5
    respawn_max_delay: float = 30.0
    respawn_max_retries: int = -1
    nice: int = 0


@dataclass(frozen=True)
class EntrySpec:
    """One ``[[node]]`` or ``[[process]]`` as written, before substitution."""

    field: str
    name: str
    kind: str | None
    cmd: tuple[str, ...]
    params: Mapping[str, Any]
    remap: Mapping[str, str]
    env: Mapping[str, str]
    supervision: Supervision
    condition: Condition | None


@dataclass(frozen=True)
class Description:
    """A checked launch description file."""

    path: Path
    description: str
    args: Mapping[str, Arg]
    entries: tuple[EntrySpec, ...]
    hub: bool | None


@dataclass(frozen=True)
class Entry:
    """A process ready to start: its name, its command and how to supervise it.

    ``params`` repeats, for a node, the ``--param`` values of its command (for checks).
    """

    name: str
    kind: str | None
    cmd: tuple[str, ...]
    env: Mapping[str, str]
    supervision: Supervision
    params: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """A resolved description: argument values and the entries to start, hub first."""

    path: Path
    description: str
    args: Mapping[str, str]
    entries: tuple[Entry, ...]


def find(name_or_file: str) -> Path:
    """Locate a description: a path, or the name of one in the package's ``launch/`` folder.

    Raises
    ------
    LaunchError
        When there is no such file.
    """
    if "/" in name_or_file or name_or_file.endswith(".toml"):
        path = Path(package_path(name_or_file))
    else:
        path = LAUNCH_DIR / f"{name_or_file}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in LAUNCH_DIR.glob("*.toml")))
        raise LaunchError(path, "file", f"no such launch description (shipped: {known})")
    return path


def load(path: str | Path) -> Description:
    """Read and check a launch description.

    Raises
    ------
    LaunchError
        For a missing or unreadable file, bad TOML, an unknown key, a wrong type, a missing
        field, a bad condition or a substitution of an undeclared argument.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise LaunchError(path, "file", exc.strerror or str(exc)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise LaunchError(path, "toml", str(exc)) from None
    top = _Fields(path, "", data)
    text = top.get("description", (str,), "")
    hub = top.get("hub", (bool,), None)
    args = _read_args(path, top.get("arg", (dict,), {}))
    # Plain commands (device emulators, helpers) start before the nodes that may use them.
    entries = [
        _read_entry(path, f"process[{i}]", t, args, False) for i, t in enumerate(top.get("process", (list,), []))
    ]
    entries += [_read_entry(path, f"node[{i}]", t, args, True) for i, t in enumerate(top.get("node", (list,), []))]
    top.finish()
    return Description(path, text, args, tuple(entries), hub)


def parse_assignments(items: list[str], path: str | Path) -> dict[str, str]:
    """Turn ``ARG:=VALUE`` words into a mapping; the last of duplicates wins.

    Raises
    ------
    LaunchError
        For a word without ``:=`` or with an empty name.
    """
    values: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise LaunchError(path, "arguments", f"expected ARG:=VALUE, got {item!r}")
        values[name] = value
    return values


def resolve(desc: Description, overrides: Mapping[str, str]) -> Plan:
    """Apply argument values and conditions; build each chosen entry's command.

    Raises
    ------
    LaunchError
        For an undeclared argument, a value outside an argument's choices, a missing value
        for an argument without a default, or two chosen entries with the same name.
    """
    args = _arg_values(desc, overrides)
    chosen = [e for e in desc.entries if e.condition is None or e.condition.holds(args)]
    names: dict[str, str] = {}
    for spec in chosen:
        if spec.name in names:
            raise LaunchError(desc.path, f"{spec.field}.name", f"{spec.name!r} is also the name of {names[spec.name]}")
        names[spec.name] = spec.field
    entries = [_build(spec, args) for spec in chosen]
    entries.sort(key=lambda e: e.kind != "hub")  # stable: the hub first, the rest in order
    wants_hub = desc.hub if desc.hub is not None else any(e.kind for e in entries)
    if wants_hub and not any(e.kind == "hub" for e in entries):
        if "hub" in names:
            raise LaunchError(desc.path, f"{names['hub']}.name", "'hub' is kept for the hub that the launch starts")
        # The hub is respawned at once if it dies (nodes reconnect by themselves); the launch
        # stops only if it cannot be kept running.
        hub = _build(
            EntrySpec(
                "hub",
                "hub",
                "hub",
                (),
                {},
                {},
                {},
                Supervision(
                    required=True, respawn=True, respawn_delay=0.1, respawn_max_delay=2.0, respawn_max_retries=20
                ),
                None,
            ),
            args,
        )
        entries.insert(0, hub)
    return Plan(desc.path, desc.description, args, tuple(entries))


def node_command(kind: str, name: str, params: Mapping[str, str], remap: Mapping[str, str]) -> tuple[str, ...]:
    """The command line that starts one node (the ``liquidlab run`` contract)."""
    cmd = [sys.executable, "-m", CLI_MODULE, "run", kind, "--name", name]
    for key, value in params.items():
        cmd += ["--param", f"{key}={value}"]
    for src, dst in remap.items():
        cmd += ["--remap", f"{src}:={dst}"]
    return tuple(cmd)


def format_value(value: Any) -> str:
    """Write a parameter value as ``--param`` text: strings as they are, others as JSON."""
    return value if isinstance(value, str) else json.dumps(value)


def package_path(value: str) -> str:
    """Map a ``launch/...`` path missing from the current directory to the installed package."""
    parts = Path(value).parts
    if len(parts) < 2 or parts[0] != "launch" or Path(value).exists():
        return value
    candidate = LAUNCH_DIR.joinpath(*parts[1:])
    return str(candidate) if candidate.exists() else value


class _Fields:
    """Reads typed fields from one TOML table and reports keys that nothing read."""

    def __init__(self, path: Path, where: str, table: Any) -> None:
        if not isinstance(table, dict):
            raise LaunchError(path, where or "(top)", f"expected a table, got {_kind(table)}")
        self.path, self.where, self.table = path, where, table
        self.seen: set[str] = set()

    def field(self, key: str) -> str:
        """The dotted name of a key of this table, for messages."""
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str, kinds: tuple[type, ...], default: Any = _REQUIRED) -> Any:
        """The value of ``key``, checked against ``kinds`` (float accepts int, never bool)."""
        self.seen.add(key)
        if key not in self.table:
            if default is _REQUIRED:
                raise LaunchError(self.path, self.field(key), "missing (it is required)")
            return default
        value = self.table[key]
        if not _is(value, kinds):
            wanted = " or ".join(_TYPE_NAMES[k] for k in kinds)
            raise LaunchError(self.path, self.field(key), f"expected {wanted}, got {_kind(value)} {value!r}")
        return value

    def finish(self) -> None:
        """Fail on the first key that no ``get`` asked for."""
        unknown = sorted(set(self.table) - self.seen)
        if unknown:
            known = ", ".join(sorted(self.seen))
            raise LaunchError(self.path, self.field(unknown[0]), f"unknown key (known: {known})")


_TYPE_NAMES = {
    str: "a string",
    bool: "a boolean",
    int: "an integer",
    float: "a number",
    dict: "a table",
    list: "an array",
}


def _is(value: Any, kinds: tuple[type, ...]) -> bool:
    if isinstance(value, bool):
        return bool in kinds
    if isinstance(value, int) and float in kinds:
        return True
    return isinstance(value, kinds)


def _kind(value: Any) -> str:
    return {bool: "boolean", int: "integer", float: "number", str: "string", dict: "table", list: "array"}.get(
        type(value), type(value).__name__
    )


def _read_auto(path: Path, where: str, auto: dict | None, earlier: Mapping[str, Arg]):
    """An argument's ``auto`` table as (auto, auto_by) of `Arg`."""
    if auto is None:
        return None, None
    if set(auto) == {"display", "headless"} and all(isinstance(v, str) for v in auto.values()):
        return (auto["display"], auto["headless"]), None
    if len(auto) == 1:
        ((other, values),) = auto.items()
        if other in earlier and isinstance(values, dict) and all(isinstance(v, str) for v in values.values()):
            return None, (other, dict(values))
    raise LaunchError(
        path,
        f"{where}.auto",
        'expected { display = "VALUE", headless = "VALUE" }, '
        'or { ARG = { ITS_VALUE = "VALUE", ... } } for an argument declared before',
    )


def _read_args(path: Path, table: dict[str, Any]) -> dict[str, Arg]:
    args: dict[str, Arg] = {}
    for name, body in table.items():
        where = f"arg.{name}"
        if not _NAME.match(name):
            raise LaunchError(path, where, "an argument name is a letter then letters, digits, - or _")
        fields = _Fields(path, where, body)
        default = fields.get("default", (str, int, float, bool), None)
        raw_choices = fields.get("choices", (list,), [])
        if not all(_is(c, (str, float)) for c in raw_choices):
            raise LaunchError(path, f"{where}.choices", "expected an array of strings or numbers")
        choices = tuple(format_value(c) for c in raw_choices)
        auto, auto_by = _read_auto(path, where, fields.get("auto", (dict,), None), args)
        arg = Arg(
            name,
            None if default is None else format_value(default),
            fields.get("description", (str,), ""),
            choices,
            auto,
            auto_by,
        )
        fields.finish()
        if choices and arg.default is not None and arg.default not in choices:
            raise LaunchError(path, f"{where}.default", f"{arg.default!r} is not one of {', '.join(choices)}")
        args[name] = arg
    return args


def _read_entry(path: Path, where: str, table: Any, args: Mapping[str, Arg], is_node: bool) -> EntrySpec:
    fields = _Fields(path, where, table)
    kind, cmd, params, remap = None, (), {}, {}
    if is_node:
        kind = fields.get("kind", (str,))
        if kind not in NODE_KINDS:
            raise LaunchError(path, f"{where}.kind", f"unknown node kind {kind!r} (known: {', '.join(NODE_KINDS)})")
        name = fields.get("name", (str,), kind)
        params = _read_params(fields, fields.get("params", (dict,), {}))
        remap = _read_strings(fields, "remap")
        for src, dst in remap.items():
            if not (src.startswith(("/", "$(")) and dst.startswith(("/", "$("))):
                raise LaunchError(
                    path, f"{where}.remap.{src}", f"a remap is a topic name to a topic name (/a = /b), got {dst!r}"
                )
    else:
        name = fields.get("name", (str,))
        cmd = tuple(fields.get("cmd", (list,)))
        if not cmd or not all(isinstance(c, str) for c in cmd):
            raise LaunchError(path, f"{where}.cmd", "expected a non-empty array of strings")
    if not _NAME.match(name) or name == "launch":
        raise LaunchError(
            path,
            f"{where}.name",
            f"{name!r} is not a usable name (a letter then letters, digits, - or _; 'launch' is taken by the launcher)",
        )
    env = _read_strings(fields, "env")
    supervision = _read_supervision(fields)
    condition = _read_condition(fields, args)
    fields.finish()
    spec = EntrySpec(where, name, kind, cmd, params, remap, env, supervision, condition)
    _check_substitutions(path, spec, args)
    return spec


def _read_params(fields: _Fields, table: dict[str, Any]) -> dict[str, Any]:
    for key, value in table.items():
        where = fields.field(f"params.{key}")
        if not _PARAM_KEY.match(key):
            raise LaunchError(fields.path, where, "a parameter name is letters, digits, _ or .")
        items = value if isinstance(value, list) else [value]
        if not all(_is(v, (str, int, float, bool)) for v in items):
            raise LaunchError(
                fields.path, where, f"expected a string, number, boolean or an array of them, got {value!r}"
            )
    return dict(table)


def _read_strings(fields: _Fields, key: str) -> dict[str, str]:
    table = fields.get(key, (dict,), {})
    for name, value in table.items():
        if not isinstance(value, str):
            raise LaunchError(
                fields.path, fields.field(f"{key}.{name}"), f"expected a string, got {_kind(value)} {value!r}"
            )
    return dict(table)


def _read_supervision(fields: _Fields) -> Supervision:
    base = Supervision()
    delay = float(fields.get("respawn_delay", (float,), base.respawn_delay))
    sup = Supervision(
        required=fields.get("required", (bool,), base.required),
        respawn=fields.get("respawn", (bool, str), base.respawn),
        respawn_delay=delay,
        respawn_max_delay=float(fields.get("respawn_max_delay", (float,), max(base.respawn_max_delay, delay))),
        respawn_max_retries=fields.get("respawn_max_retries", (int,), base.respawn_max_retries),
        nice=fields.get("nice", (int,), base.nice),
    )
    if isinstance(sup.respawn, str) and sup.respawn != ON_FAILURE:
        raise LaunchError(fields.path, fields.field("respawn"), f"must be true, false or {ON_FAILURE!r}")
    if sup.respawn_delay < 0:
        raise LaunchError(fields.path, fields.field("respawn_delay"), "must be >= 0 seconds")
    if sup.respawn_max_delay < sup.respawn_delay:
        raise LaunchError(
            fields.path, fields.field("respawn_max_delay"), f"must be >= respawn_delay ({sup.respawn_delay})"
        )
    if sup.respawn_max_retries < -1:
        raise LaunchError(fields.path, fields.field("respawn_max_retries"), "must be -1 (no limit) or a count >= 0")
    if not 0 <= sup.nice <= 19:
        raise LaunchError(
            fields.path, fields.field("nice"), "must be 0 to 19 (how much lower than the launcher's its priority is)"
        )
    return sup


def _read_condition(fields: _Fields, args: Mapping[str, Arg]) -> Condition | None:
    text = fields.get("if", (str,), None)
    if text is None:
        return None
    where = fields.field("if")
    values: tuple[str, ...]
    if match := _COMPARE.match(text):
        name, op, values = match[1], match[2], (_unquote(match[3]),)
    elif match := _MEMBER.match(text):
        name, op = match[1], " ".join(match[2].split())
        items = [s.strip() for s in match[3].split(",")]
        if not all(re.fullmatch(_VALUE, s) for s in items):
            raise LaunchError(fields.path, where, f"bad list in {text!r}: [x, y, ...] of words")
        values = tuple(_unquote(s) for s in items)
    else:
        raise LaunchError(
            fields.path,
            where,
            f"cannot read {text!r}: expected `ARG == VALUE`, `ARG != VALUE`, `ARG in [X, Y]` or `ARG not in [X, Y]`",
        )
    if name not in args:
        raise LaunchError(fields.path, where, f"{name!r} is not a declared argument")
    wrong = [v for v in values if args[name].choices and v not in args[name].choices]
    if wrong:
        raise LaunchError(
            fields.path, where, f"{wrong[0]!r} is not one of the choices of {name}: {', '.join(args[name].choices)}"
        )
    return Condition(name, op, values, text)


def _unquote(text: str) -> str:
    return text[1:-1] if text[:1] in "'\"" and len(text) >= 2 else text


def _strings(spec: EntrySpec) -> Iterator[tuple[str, str]]:
    """Every string of an entry that substitutions apply to, with its field."""
    for i, word in enumerate(spec.cmd):
        yield f"cmd[{i}]", word
    for key, value in spec.params.items():
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str):
                yield f"params.{key}", v
    for table in ("remap", "env"):
        for key, value in getattr(spec, table).items():
            yield f"{table}.{key}", key
            yield f"{table}.{key}", value


def _check_substitutions(path: Path, spec: EntrySpec, args: Mapping[str, Arg]) -> None:
    for where, text in _strings(spec):
        for match in _SUBST.finditer(text):
            words = match[1].split()
            if words == ["python"] or (len(words) == 2 and words[0] == "arg" and words[1] in args):
                continue
            reason = (
                f"$(arg {words[1]}): {words[1]!r} is not a declared argument"
                if len(words) == 2 and words[0] == "arg"
                else f"unknown substitution {match[0]!r} (known: $(arg NAME), $(python))"
            )
            raise LaunchError(path, f"{spec.field}.{where}", reason)


def _substitute(text: str, args: Mapping[str, str]) -> str:
    def one(match: re.Match[str]) -> str:
        words = match[1].split()
        return sys.executable if words == ["python"] else args[words[1]]

    return _SUBST.sub(one, text)


def _arg_values(desc: Description, overrides: Mapping[str, str]) -> dict[str, str]:
    for name in overrides:
        if name not in desc.args:
            declared = ", ".join(desc.args) or "none"
            raise LaunchError(
                desc.path, f"arg.{name}", f"set on the command line but not declared (declared: {declared})"
            )
    values: dict[str, str] = {}
    for name, arg in desc.args.items():
        value = overrides.get(name, arg.default)
        if value is None:
            raise LaunchError(desc.path, f"arg.{name}", f"has no default: set it with {name}:=VALUE")
        if arg.choices and value not in arg.choices:
            raise LaunchError(desc.path, f"arg.{name}", f"{value!r} is not one of {', '.join(arg.choices)}")
        if value == "auto" and arg.auto is not None:
            value = arg.auto[0] if os.environ.get("DISPLAY") else arg.auto[1]
        elif value == "auto" and arg.auto_by is not None:
            other, by = arg.auto_by
            if values[other] not in by:
                raise LaunchError(
                    desc.path, f"arg.{name}.auto", f"says nothing for {other} = {values[other]!r} (set {name}:=VALUE)"
                )
            value = by[values[other]]
        values[name] = value
    return values


def _build(spec: EntrySpec, args: Mapping[str, str]) -> Entry:
    env = {_substitute(k, args): _substitute(v, args) for k, v in spec.env.items()}
    if spec.kind is None:
        cmd = tuple(_substitute(word, args) for word in spec.cmd)
        return Entry(spec.name, None, cmd, env, spec.supervision)
    params = {}
    for key, value in spec.params.items():
        if isinstance(value, list):
            value = [_substitute(v, args) if isinstance(v, str) else v for v in value]
        elif isinstance(value, str):
            value = package_path(_substitute(value, args))
            if value == "":
                continue  # an empty argument leaves the parameter at the node's default
        params[key] = format_value(value)
    remap = {_substitute(k, args): _substitute(v, args) for k, v in spec.remap.items()}
    return Entry(spec.name, spec.kind, node_command(spec.kind, spec.name, params, remap), env, spec.supervision, params)
