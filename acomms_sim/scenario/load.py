"""Reading a scenario: YAML (safe loader) -> overrides -> normalise -> defaults + validate.

Lives here: ``load_scenario`` (a path or a bundled name, ``--set`` overrides, seed and duration
overrides), ``ScenarioError`` (every problem at once, each one line
``FILE:LINE:COL: key.path: message (expected ...)``), the YAML position index that makes those
lines point at the right place, and ``dump_resolved`` (the scenario with every default filled
in, which loads back to the same scenario). Not here: the schema (``schema.py``) or building a
world (``build.py``).
"""

from __future__ import annotations

import difflib
import re
import types
import typing
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from acomms_sim.scenario.schema import Scenario, cross_check, unknown_nodes

BUNDLED_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class ScenarioWarning(UserWarning):
    """Something in a scenario that will run but probably not as meant."""


@dataclass(frozen=True)
class Issue:
    """One problem in a scenario, with where it is."""

    file: str
    line: int
    col: int
    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.path or '<top>'}: {self.message}"


class ScenarioError(Exception):
    """A scenario that cannot be used; ``issues`` lists every problem found."""

    def __init__(self, issues: Sequence[Issue]) -> None:
        self.issues = list(issues)
        super().__init__(self.format())

    def format(self) -> str:
        """One line per problem."""
        return "\n".join(str(i) for i in self.issues)


# --- finding a scenario --------------------------------------------------------------------
def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario names and their files."""
    return {p.stem: p for p in sorted(BUNDLED_DIR.glob("*.yaml"))}


def resolve_source(path_or_name: str | Path) -> Path:
    """The file a SCENARIO argument means: an existing path, or a bundled scenario's name."""
    p = Path(path_or_name)
    try:
        if p.exists():
            return p  # read_text says what it is if it is not a regular file
    except (OSError, ValueError):  # a name too long, or holding a NUL
        pass
    bundled = bundled_scenarios()
    if str(path_or_name) in bundled:
        return bundled[str(path_or_name)]
    close = difflib.get_close_matches(str(path_or_name), list(bundled), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ScenarioError([Issue(str(path_or_name), 1, 1, "", (
        f"no such file or bundled scenario{hint} (expected a path or one of: "
        f"{', '.join(bundled)})"))])


# --- YAML with positions -------------------------------------------------------------------
Path_ = tuple[str | int, ...]


class _Marks:
    """Where each key and value of a YAML document is (1-based line and column)."""

    def __init__(self) -> None:
        self.key: dict[Path_, tuple[int, int]] = {}
        self.value: dict[Path_, tuple[int, int]] = {(): (1, 1)}

    def walk(self, node: yaml.Node, path: Path_, issues: list[tuple[Path_, str, tuple[int, int]]]
             ) -> None:
        self.value[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, yaml.ScalarNode):
            bad = _bad_text(node.value)
            if bad:
                issues.append((path, bad, self.value[path]))
        if isinstance(node, yaml.MappingNode):
            seen: set[str] = set()
            for k, v in node.value:
                key = str(k.value)
                at = (k.start_mark.line + 1, k.start_mark.column + 1)
                bad = _bad_text(key)
                if bad:
                    issues.append((path + (key.encode("unicode_escape").decode("ascii"),),
                                   f"key {bad}", at))
                    continue
                if key in seen:
                    issues.append((path + (key,), "duplicate key (expected each key once)",
                                   at))
                seen.add(key)
                self.key[path + (key,)] = at
                self.walk(v, path + (key,), issues)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                self.walk(v, path + (i,), issues)


class ScenarioLoader(yaml.SafeLoader):
    """The safe loader, reading ``1e-3`` and ``5E+6`` as numbers as YAML 1.2 does (PyYAML
    follows YAML 1.1, which needs a dot, and would hand the schema the string "1e-3")."""


ScenarioLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


MAX_DEPTH = 32
"""The deepest nesting of lists and mappings a scenario may use (it needs about 6)."""
MAX_NODES = 200_000
"""The most values a document may hold once its aliases are expanded (a scenario of 64 agents
with long waypoint and dropout lists holds a few thousand); this stops "billion laughs"."""
MAX_FILE_BYTES = 16 * 2**20
"""The largest scenario or sweep file read (16 MiB)."""


def _at(mark: Any) -> tuple[int, int]:
    return (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)


def check_shape(text: str, filename: str) -> None:
    """Refuse, before building anything, a YAML document nested deeper than ``MAX_DEPTH``, one
    whose aliases refer to themselves (``&x [*x]``), or one whose aliases expand to more than
    ``MAX_NODES`` values. Reads the event stream, which needs no recursion and no expansion."""
    open_anchors: list[str | None] = []
    sizes: dict[str, int] = {}
    counts: list[int] = [0]
    # where we are, for the error's key path: per open collection, its path and its next
    # key (mappings; None while a key is awaited) or index (sequences)
    frames: list[tuple[Path_, list[Any]]] = []
    total = 0
    where = ""

    def advance(event: yaml.Event) -> Path_ | None:
        """Step the position past one node; returns the node's path if it is a value."""
        if not frames:
            return ()
        path, state = frames[-1]
        if state[1] == "seq":
            state[0] = (state[0] or 0) + 1
            return path + (state[0] - 1,)
        if state[2]:  # a key
            state[0] = str(event.value) if isinstance(event, yaml.ScalarEvent) else "?"
            state[2] = False
            return None
        state[2] = True
        return path + (state[0],)

    for event in yaml.parse(text, Loader=ScenarioLoader):
        at = _at(event.start_mark)
        if isinstance(event, yaml.NodeEvent) and not isinstance(event, yaml.CollectionEndEvent):
            own = advance(event)
            where = _dotted(own if own is not None else frames[-1][0])
        if isinstance(event, yaml.CollectionStartEvent):
            seq = isinstance(event, yaml.SequenceStartEvent)
            frames.append((own or (), [None, "seq" if seq else "map", True]))
            if len(open_anchors) >= MAX_DEPTH:
                raise ScenarioError([Issue(filename, *at, where, (
                    f"lists and mappings nested more than {MAX_DEPTH} deep (expected a "
                    "scenario's few levels)"))])
            open_anchors.append(event.anchor)
            counts.append(1)
            total += 1
        elif isinstance(event, yaml.CollectionEndEvent):
            frames.pop()
            anchor = open_anchors.pop()
            size = counts.pop()
            if anchor is not None:
                sizes[anchor] = size
            counts[-1] += size
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                sizes[event.anchor] = 1
            counts[-1] += 1
            total += 1
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor in open_anchors:
                raise ScenarioError([Issue(filename, *at, where, (
                    f"alias *{event.anchor} refers to the value that contains it (expected "
                    "an alias of a finished value)"))])
            if event.anchor not in sizes:
                raise ScenarioError([Issue(filename, *at, where, (
                    f"alias *{event.anchor} names no anchor before it (expected &"
                    f"{event.anchor} earlier in the file)"))])
            counts[-1] += sizes[event.anchor]
            total += sizes[event.anchor]
        if total > MAX_NODES:
            raise ScenarioError([Issue(filename, *at, where, (
                f"the document expands to more than {MAX_NODES} values through its aliases "
                "(expected a scenario of a few thousand values)"))])


def _yaml_problem(problem: str) -> str:
    """PyYAML's ``expected X, but found Y`` as ``found Y (expected X)``; known problems get
    the expectation spelled out."""
    problem = problem.replace("'<stream end>'", "the end of the file")
    for sep in (", but found ", ", but got "):
        if problem.startswith("expected ") and sep in problem:
            want, got = problem.removeprefix("expected ").split(sep, 1)
            return f"found {got} (expected {want})"
    if problem.startswith("but found another document"):
        return "found a second document (expected one YAML document)"
    if "'\\t'" in problem or "\t" in problem:
        return f"{problem} (expected spaces: YAML does not indent with tabs)"
    if problem.startswith("could not determine a constructor"):
        return f"{problem} (expected plain YAML: no tags)"
    return problem if "(expected" in problem else f"{problem} (expected well-formed YAML)"


def _syntax_error(exc: yaml.MarkedYAMLError, filename: str) -> ScenarioError:
    problem = str(exc.problem or exc)
    context = str(exc.context or "")
    if context.startswith(("while parsing a flow", "while scanning a quoted", "while scanning "
                           "a block")) and exc.context_mark is not None:
        # an unclosed bracket or quote: point where it opened, say where it ran out
        line, col = _at(exc.problem_mark)
        what = context.removeprefix("while parsing a ").removeprefix("while scanning a ")
        text = _yaml_problem(problem)
        found, _, want = text.partition(" (expected ")
        return ScenarioError([Issue(filename, *_at(exc.context_mark), "", (
            f"YAML syntax: the {what} that starts here is not closed: {found} at line "
            f"{line}, column {col} (expected {want or 'it closed'}"
            + ("" if want else ")")))])
    return ScenarioError([Issue(filename, *_at(exc.problem_mark or exc.context_mark), "",
                                f"YAML syntax: {_yaml_problem(problem)}")])


def safe_yaml(text: str, filename: str) -> tuple[Any, yaml.Node | None]:
    """The data and node tree of one YAML document, after ``check_shape``; any YAML problem is
    a ``ScenarioError``."""
    try:
        check_shape(text, filename)
        node = yaml.compose(text, Loader=ScenarioLoader)
        data = yaml.load(text, Loader=ScenarioLoader)  # noqa: S506 - a safe loader
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, filename) from None
    except (yaml.YAMLError, ValueError, OverflowError) as exc:  # e.g. a timestamp out of range
        raise ScenarioError([Issue(filename, 1, 1, "", f"YAML: {exc} (expected well-formed "
                                   "YAML)")]) from None
    return data, node


def _bad_text(text: str) -> str:
    """What is wrong with a string no scenario should hold (a NUL, a control character, a lone
    surrogate, which no file name or UTF-8 output can carry), or ''."""
    for ch in text:
        o = ord(ch)
        if o == 0:
            return "contains a NUL character (expected printable text)"
        if 0xD800 <= o <= 0xDFFF:
            return (f"contains a lone surrogate U+{o:04X}, which is not text (expected "
                    "printable text)")
        if (o < 0x20 and ch not in "\t\n\r") or 0x7F <= o < 0xA0:
            return f"contains the control character U+{o:04X} (expected printable text)"
    return ""


def parse_yaml(text: str, filename: str) -> tuple[Any, _Marks]:
    """Parse with the safe loader; syntax errors, duplicate keys, nesting too deep, aliases
    that refer to themselves or expand too far, and text no file should hold (NUL, lone
    surrogates) become ``ScenarioError``."""
    marks = _Marks()
    data, node = safe_yaml(text, filename)
    found: list[tuple[Path_, str, tuple[int, int]]] = []
    if node is not None:
        marks.walk(node, (), found)
    if found:
        raise ScenarioError([Issue(filename, at[0], at[1], _dotted(p), msg)
                             for p, msg, at in found])
    return data, marks


def read_text(source: Path, filename: str) -> str:
    """A scenario or sweep file's text: a regular file of at most ``MAX_FILE_BYTES`` bytes in
    UTF-8; a FIFO, device or folder is refused before reading (it could block or never end)."""
    import stat

    try:
        mode = source.stat().st_mode
        if not stat.S_ISREG(mode):
            kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO (named pipe)"
                    if stat.S_ISFIFO(mode) else "a character device" if stat.S_ISCHR(mode)
                    else "a block device" if stat.S_ISBLK(mode) else "a socket"
                    if stat.S_ISSOCK(mode) else "not a regular file")
            raise ScenarioError([Issue(filename, 1, 1, "", (
                f"is {kind} (expected a YAML file)"))])
        with source.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise ScenarioError([Issue(filename, 1, 1, "", (
                f"is larger than {MAX_FILE_BYTES // 2**20} MiB (expected a scenario file)"))])
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScenarioError([Issue(filename, line, col, "", (
            f"byte 0x{raw[exc.start]:02x} is not UTF-8 (expected a UTF-8 text file)"))]
                            ) from None
    except OSError as exc:
        raise ScenarioError([Issue(filename, 1, 1, "", f"cannot read: {exc.strerror or exc}")]
                            ) from None


def _dotted(path: Iterable[str | int]) -> str:
    return ".".join(str(p) for p in path)


# --- overrides -----------------------------------------------------------------------------
def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> tuple[
        dict[str, Any], dict[Path_, str]]:
    """Apply ``KEY.PATH=VALUE`` overrides (VALUE read as YAML, so typed by the schema later).

    Returns the new data and, for each overridden path, the override text (for error lines).
    """
    out: dict[str, Any] = _copy(data)
    origin: dict[Path_, str] = {}
    issues = []
    for text in overrides:
        key, sep, raw = text.partition("=")
        bad = _bad_text(text)
        if bad:
            issues.append(Issue("--set", 1, 1, key.encode("unicode_escape").decode("ascii"),
                                bad))
            continue
        if not sep or not key.strip():
            issues.append(Issue("--set", 1, 1, key, f"{text!r} is not KEY.PATH=VALUE"))
            continue
        names = key.strip().split(".")
        if any(not n.strip() for n in names):
            issues.append(Issue("--set", 1, 1, key, f"{key!r} has an empty part (expected "
                                "KEY.PATH such as comms.loss.p)"))
            continue
        try:
            check_shape(raw, "--set")
            value = yaml.load(raw, Loader=ScenarioLoader) if raw.strip() else None  # noqa: S506
        except ScenarioError as exc:
            issues.extend(Issue("--set", 1, 1, key, f"{i.message} [from --set {text}]")
                          for i in exc.issues)
            continue
        except (yaml.YAMLError, ValueError, OverflowError):
            value = raw
        # only ASCII digits index a list ('²'.isdigit() is true, but it is no index)
        parts: list[str | int] = [int(p) if p.isascii() and p.isdigit() else p for p in names]
        node: Any = out
        ok = True
        for depth, part in enumerate(parts[:-1]):
            nxt = parts[depth + 1]
            if isinstance(node, dict):
                current = node.get(part)
                if current is not None and not isinstance(current, dict | list):
                    where = _dotted(parts[: depth + 1])
                    issues.append(Issue("--set", 1, 1, key, (
                        f"{where} holds {_short_value(current)}, which has no "
                        f"{'items' if isinstance(nxt, int) else 'keys'} (expected a path to "
                        "a key, such as comms.loss.p)")))
                    ok = False
                    break
                if current is None:
                    node[part] = [] if isinstance(nxt, int) else {}
                    origin.setdefault(tuple(parts[: depth + 1]), text)
                node = node[part]
            elif isinstance(node, list) and isinstance(part, int) and part < len(node):
                node = node[part]
            else:
                issues.append(Issue("--set", 1, 1, key, "cannot index into this value"))
                ok = False
                break
        if not ok:
            continue
        last = parts[-1]
        if isinstance(node, dict):
            node[last] = value
        elif isinstance(node, list) and isinstance(last, int) and last < len(node):
            node[last] = value
        else:
            issues.append(Issue("--set", 1, 1, key, "no such list item"))
            continue
        origin[tuple(parts)] = text
    if issues:
        raise ScenarioError(issues)
    return out, origin


def _short_value(x: Any) -> str:
    text = repr(x)
    return text if len(text) <= 30 else text[:27] + "..."


def _copy(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy(v) for v in x]
    return x


# --- locating pydantic errors --------------------------------------------------------------
_MISMATCH = {"model_type", "model_attributes_type", "dict_type", "list_type", "tuple_type",
             "float_type", "float_parsing", "int_type", "int_parsing", "int_from_float",
             "bool_type", "bool_parsing", "string_type", "literal_error", "is_instance_of",
             "none_required"}


def _raw_path(data: Any, loc: Sequence[str | int], missing: bool = False
              ) -> tuple[Path_, bool]:
    """Map a pydantic location (which holds union tags) onto the raw data's path; the flag
    says whether the last element exists in the data (``missing``: the error is about a key
    absent from the data, so its last element is a key, not a union tag)."""
    node = data
    path: list[str | int] = []
    found = True
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(node, dict) and isinstance(part, str) and part in node:
            node = node[part]
            path.append(part)
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
            path.append(part)
        elif last and missing and isinstance(node, dict) and isinstance(part, str):
            path.append(part)
            found = False
        # anything else is a union tag (no key has a space) or a wrapped list index: not in
        # the data
    return tuple(path), found


def _fields_of(tp: Any) -> list[type[BaseModel]]:
    """The models a type annotation may hold (through Annotated, unions and lists)."""
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    if origin is typing.Annotated:
        return _fields_of(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType, list, tuple):
        return [m for a in typing.get_args(tp) for m in _fields_of(a)]
    return []


def _model_at(data: Any, path: Path_, root: type[BaseModel] = Scenario
              ) -> type[BaseModel] | None:
    """The schema model of the mapping at ``path`` in the raw data (by its fields and kind)."""
    models: list[type[BaseModel]] = [root]
    node = data
    for part in path:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        nxt: list[type[BaseModel]] = []
        for m in models:
            f = m.model_fields.get(part)
            if f is not None:
                nxt.extend(_fields_of(f.annotation))
        models = nxt
        node = node.get(part) if isinstance(node, dict) else None
    if len(models) > 1 and isinstance(node, dict) and "kind" in node:
        for m in models:
            kind = m.model_fields.get("kind")
            if kind is not None and node["kind"] in typing.get_args(kind.annotation):
                return m
    return models[0] if models else None


_KINDS = {"string_type": "text", "list_type": "a list", "tuple_type": "a list",
          "dict_type": "a mapping", "model_type": "a mapping", "model_attributes_type":
          "a mapping", "bool_type": "true or false", "bool_parsing": "true or false",
          "none_required": "null", "float_type": "a number", "float_parsing": "a number",
          "int_type": "a whole number", "int_parsing": "a whole number"}


def _described(value: Any) -> str:
    kind = ("a boolean" if isinstance(value, bool) else "a string" if isinstance(value, str)
            else "a number" if isinstance(value, int | float) else "a list"
            if isinstance(value, list | tuple) else "a mapping" if isinstance(value, dict)
            else "null" if value is None else type(value).__name__)
    text = repr(value)
    return f"{kind} ({text if len(text) <= 30 else text[:27] + '...'})"


def _message(err: dict[str, Any]) -> str:
    """An error's text in the contract's form, ``what is wrong (expected ...)``."""
    t = err["type"]
    msg = str(err["msg"]).removeprefix("Value error, ")
    if t in _KINDS and msg.startswith("Input should be"):
        return f"{_described(err.get('input'))} is not {_KINDS[t]} (expected {_KINDS[t]})"
    if t == "literal_error":
        return f"{_described(err.get('input'))} is not allowed"
    if t in ("too_short", "too_long", "string_too_long", "string_too_short"):
        return msg.replace("Input should have", "has").replace("String should have", "has")
    if t == "int_parsing_size":  # pydantic's limit on the digits of a whole number
        return f"{_described(err.get('input'))} is too large a whole number to read"
    return msg


def _expected(err: dict[str, Any]) -> str:
    ctx = err.get("ctx") or {}
    t = err["type"]
    if t in ("too_short", "string_too_short"):
        return f" (expected at least {ctx.get('min_length')})"
    if t in ("too_long", "string_too_long"):
        return f" (expected at most {ctx.get('max_length')})"
    if t == "greater_than":
        return f" (expected a number > {ctx.get('gt')})"
    if t == "greater_than_equal":
        return f" (expected a number >= {ctx.get('ge')})"
    if t == "less_than_equal":
        return f" (expected a number <= {ctx.get('le')})"
    if t == "less_than":
        return f" (expected a number < {ctx.get('lt')})"
    if t == "literal_error":
        return f" (expected {ctx.get('expected')})"
    if t == "int_parsing_size":
        return " (expected a whole number within the key's bounds: docs/scenario-format.md)"
    return ""


def _translate(exc: ValidationError, data: Any, marks: _Marks, filename: str,
               origin: dict[Path_, str], model: type[BaseModel] = Scenario) -> list[Issue]:
    errs = exc.errors(include_url=False)
    located: list[tuple[Path_, bool, Any]] = []
    for err in errs:
        path, found = _raw_path(data, err["loc"], missing=err["type"] == "missing")
        located.append((path, found, err))
    # A union reports every branch; keep the branch that matches the input (drop type
    # mismatches at a path where a deeper or other error explains the problem).
    keep: list[tuple[Path_, bool, Any]] = []
    for path, found, err in located:
        if err["type"] in _MISMATCH and any(
                p[: len(path)] == path and (o["type"] not in _MISMATCH or len(p) > len(path))
                for p, _, o in located if o is not err):
            continue
        keep.append((path, found, err))
    merged: dict[Path_, list[tuple[bool, dict[str, Any]]]] = {}
    for path, found, err in keep:
        merged.setdefault(path, []).append((found, err))
    issues = []
    for path, group in merged.items():
        found, first = group[0]
        t = first["type"]
        if t == "extra_forbidden":
            key = str(path[-1])
            found_model = _model_at(data, path[:-1], model)
            choices = sorted(found_model.model_fields) if found_model is not None else []
            close = difflib.get_close_matches(key, choices, n=1)
            msg = f"unknown key {key!r}" + (f"; did you mean {close[0]!r}?" if close else "") + (
                f" (expected one of: {', '.join(choices)})" if choices else "")
            at = marks.key.get(path, marks.value.get(path[:-1], (1, 1)))
        elif t == "union_tag_invalid":
            ctx = first.get("ctx") or {}
            tags = [x.strip(" '") for x in str(ctx.get("expected_tags", "")).split(",")]
            tag = str(ctx.get("tag"))
            close = difflib.get_close_matches(tag, tags, n=1)
            msg = f"unknown kind {tag!r}" + (f"; did you mean {close[0]!r}?" if close else "") + (
                f" (expected one of: {', '.join(tags)})")
            at = marks.value.get(path + ("kind",)) or marks.value.get(path, (1, 1))
            path = path + ("kind",)
        elif t == "union_tag_not_found":
            msg = "missing key 'kind' (expected kind: NAME, which picks the model)"
            at = marks.value.get(path, (1, 1))
        elif t == "missing":
            msg = f"missing required key {str(path[-1])!r} (expected {path[-1]}: VALUE)"
            at = marks.value.get(path[:-1], (1, 1))
        else:
            texts = []
            for _, e in group:
                text = _message(e)
                text += "" if "(expected" in text else _expected(e)
                if text not in texts:
                    texts.append(text)
            msg = " or ".join(texts) if len(texts) > 1 else texts[0]
            at = marks.value.get(path) or marks.key.get(path) or marks.value.get(path[:-1],
                                                                                  (1, 1))
        src = _override_origin(path, origin)
        if src is not None:
            issues.append(Issue("--set", 1, 1, _dotted(path), f"{msg} [from --set {src}]"))
        else:
            issues.append(Issue(filename, at[0], at[1], _dotted(path), msg))
    issues.sort(key=lambda i: (i.file != filename, i.line, i.col))
    return issues


def _override_origin(path: Path_, origin: dict[Path_, str]) -> str | None:
    best = max((p for p in origin if path[: len(p)] == p), key=len, default=None)
    return None if best is None else origin[best]


# --- the pipeline --------------------------------------------------------------------------
def normalise(data: Any, filename: str, default_name: str) -> dict[str, Any]:
    """Shape checks and conveniences before validation: a mapping at the top, ``name`` from the
    file's stem when omitted."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError([Issue(filename, 1, 1, "", "a scenario is a mapping of sections "
                                   "(expected keys such as version, agents, comms)")])
    data = _copy(data)
    data.setdefault("name", default_name)
    return data


def locate(loc: Path_, msg: str, marks: _Marks, filename: str,
           origin: dict[Path_, str] | None = None) -> Issue:
    """An Issue at ``loc``: where it is in the file, or the ``--set`` it came from."""
    src = _override_origin(loc, origin or {})
    if src is not None:
        return Issue("--set", 1, 1, _dotted(loc), f"{msg} [from --set {src}]")
    # the key itself, or else the nearest section the file does write
    at = next((marks.value.get(loc[:k]) or marks.key.get(loc[:k])
               for k in range(len(loc), 0, -1)
               if loc[:k] in marks.value or loc[:k] in marks.key), None) or (1, 1)
    return Issue(filename, at[0], at[1], _dotted(loc), msg)


def located_issues(exc: ValidationError, data: Any, marks: _Marks, filename: str, *,
                   model: type[BaseModel] = Scenario,
                   origin: dict[Path_, str] | None = None) -> list[Issue]:
    """The located ``Issue`` list of a pydantic ``ValidationError`` raised validating ``data``
    (parsed by :func:`parse_yaml` from ``filename``, whose positions are ``marks``) against
    ``model``: what the scenario's own errors look like, for any other file validated with
    pydantic (sweep files, dropout files, a plug-in's parameters)."""
    return _translate(exc, data, marks, filename, origin or {}, model=model)


def validate(data: dict[str, Any], marks: _Marks, filename: str,
             origin: dict[Path_, str] | None = None) -> tuple[Scenario, list[Issue]]:
    """Defaults and validation: the frozen ``Scenario``, and the warnings found."""
    origin = origin or {}

    def issue(loc: Path_, msg: str) -> Issue:
        return locate(loc, msg, marks, filename, origin)

    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        issues = _translate(exc, data, marks, filename, origin)
        # Report unknown node names too, so that one pass shows every problem.
        issues += [issue(loc, msg) for loc, msg in unknown_nodes(data)]
        issues.sort(key=lambda i: (i.file != filename, i.line, i.col))
        raise ScenarioError(issues) from None

    errors, warns = cross_check(scenario)
    issues = [issue(loc, msg) for loc, msg in errors]
    for loc, msg, kind in plugin_errors(scenario, data):
        # placed as the built-ins' are: a missing key at its mapping, an unknown one at itself
        it = issue(loc[:-1] if kind == "missing" else loc, msg)
        if it.file == filename and kind in ("missing", "extra_forbidden"):
            at = (marks.value.get(loc[:-1], (1, 1)) if kind == "missing"
                  else marks.key.get(loc, (it.line, it.col)))
            it = Issue(it.file, at[0], at[1], _dotted(loc), it.message)
        issues.append(it)
    if issues:
        raise ScenarioError(issues)
    return scenario, [issue(loc, msg) for loc, msg in warns]


def plugin_errors(scenario: Scenario, data: Any) -> list[tuple[Path_, str, str]]:
    """Every plug-in the scenario names, resolved and its parameters validated
    (``plugins.check_scenario``), the errors at their paths in ``data`` as written (None: the
    scenario's own dump)."""
    from acomms_sim.scenario.plugins import check_scenario

    def describe(err: dict[str, Any]) -> str:
        if err["type"] == "missing":
            key = err["loc"][-1]
            return f"missing required key {str(key)!r} (expected {key}: VALUE)"
        text = _message(err)
        return text + ("" if "(expected" in text else _expected(err))

    errors, _ = check_scenario(scenario, describe)
    if errors and data is None:
        data = scenario.model_dump(mode="json")
    return [(_raw_path(data, loc, missing=kind == "missing")[0], msg, kind)
            for loc, msg, kind in errors]


def check(scenario: Scenario, filename: str = "<scenario>") -> list[Issue]:
    """Run the cross-section checks on a Scenario built in Python (no file positions): raise
    ``ScenarioError`` on errors, return the warnings."""
    errors, warns = cross_check(scenario)
    errors += [(loc, msg) for loc, msg, _ in plugin_errors(scenario, None)]
    if errors:
        raise ScenarioError([Issue(filename, 1, 1, _dotted(loc), msg) for loc, msg in errors])
    return [Issue(filename, 1, 1, _dotted(loc), msg) for loc, msg in warns]


@dataclass(frozen=True)
class Loaded:
    """A loaded scenario with where it came from and its warnings."""

    scenario: Scenario
    source: Path
    warnings: list[Issue]


def load(path_or_name: str | Path, overrides: Sequence[str] = (), *, seed: int | None = None,
         duration: float | None = None) -> Loaded:
    """Load and validate a scenario file or bundled scenario (see ``load_scenario``)."""
    source = resolve_source(path_or_name)
    filename = str(source)
    text = read_text(source, filename)
    data, marks = parse_yaml(text, filename)
    data = normalise(data, filename, source.stem)
    extra = list(overrides)
    if seed is not None:
        extra.append(f"seed={seed}")
    if duration is not None:
        extra.append(f"duration={duration}")
    data, origin = apply_overrides(data, extra)
    scenario, warns = validate(data, marks, filename, origin)
    from acomms_sim.scenario.schedule import inline_schedule_files

    scenario, more = inline_schedule_files(
        scenario, [source.parent, Path.cwd()],
        lambda loc, msg: locate(loc, msg, marks, filename, origin))
    return Loaded(scenario, source, warns + more)


def load_scenario(path_or_name: str | Path, overrides: Sequence[str] = (), *,
                  seed: int | None = None, duration: float | None = None) -> Scenario:
    """Load a scenario: a YAML file's path or a bundled scenario's name.

    Parameters
    ----------
    path_or_name : str or Path
    overrides : sequence of str
        ``"KEY.PATH=VALUE"`` items, as ``--set`` takes them (``"comms.loss.p=0.2"``).
    seed, duration : optional
        Override ``seed`` and ``duration``.

    Returns
    -------
    Scenario
        Frozen and valid. Warnings (e.g. TDMA slots too short) are issued as
        ``ScenarioWarning``.

    Raises
    ------
    ScenarioError
        With every problem found, each located in the file.
    """
    loaded = load(path_or_name, overrides, seed=seed, duration=duration)
    for w in loaded.warnings:
        warnings.warn(str(w), ScenarioWarning, stacklevel=2)
    return loaded.scenario


def dump_resolved(scenario: Scenario) -> str:
    """The scenario as YAML with every default filled in (loads back to an equal scenario);
    a comment line above it names each plug-in's distribution and version."""
    from acomms_sim.scenario.plugins import resolved_comment

    data = scenario.model_dump(mode="json")
    return resolved_comment(scenario) + yaml.safe_dump(data, sort_keys=False,
                                                       default_flow_style=None, width=100)
