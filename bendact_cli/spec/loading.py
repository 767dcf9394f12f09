"""Load a YAML spec into a pydantic model, with errors that name the key path and line.

``load_spec(path, Model)`` reads the file, rejects duplicate keys, validates the
data and raises :class:`~bendact_cli.errors.SpecError` whose one-line message
reads, for instance::

    rods[0].n_elements (line 7): Input should be greater than or equal to 1
"""

from __future__ import annotations

import re
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from bendact_cli.errors import SpecError

M = TypeVar("M", bound=BaseModel)

Loc = tuple[Any, ...]


def format_key(loc: Loc) -> str:
    """``("rods", 0, "section", "E")`` -> ``"rods[0].section.E"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


#: Nesting depth of mappings/lists a spec may have (the shipped configs reach 6).
MAX_DEPTH = 50
#: Values and lines a spec may have as written (commas, line breaks and list dashes counted before
#: parsing; the shipped configs have < 200).
MAX_ITEMS = 50_000
#: Values a spec may hold once its aliases are expanded (the shipped configs hold < 500); an
#: alias bomb (aliases of aliases, a few hundred bytes) expands to billions and is refused here.
MAX_EXPANDED_NODES = 200_000

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _LineLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys and nesting deeper than :data:`MAX_DEPTH`."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # noqa: D401 - PyYAML hook
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise SpecError(f"the spec is nested more than {MAX_DEPTH} levels deep", line=mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:
            continue  # a YAML merge key ('<<: *anchor'): its keys may be overridden here
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise SpecError("a mapping key must be a plain value, not a list or mapping",
                            line=key_node.start_mark.line + 1) from None
        if key in seen:
            raise SpecError(f"duplicate key '{key}' (first given on line {seen[key]})",
                            line=key_node.start_mark.line + 1)
        seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _expanded_size(root: yaml.Node) -> int:
    """Number of values of the tree once aliases are expanded, memoised over the shared nodes
    (linear in the composed graph, whatever the expansion); saturates far above the limit."""
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:  # iterative post-order: children are sized before their parent
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        kids = _children(node)
        if children_done or not kids:
            sizes[id(node)] = min(1 + sum(sizes[id(k)] for k in kids), 10 * MAX_EXPANDED_NODES)
            open_nodes.discard(id(node))
        else:
            if id(node) in open_nodes:
                raise SpecError("an alias refers to the list or mapping that contains it (a recursive "
                                "structure)", line=node.start_mark.line + 1)
            open_nodes.add(id(node))
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in sizes)
    return sizes[id(root)]


def _line_map(node: yaml.Node, prefix: Loc = (), lines: dict[Loc, int] | None = None) -> dict[Loc, int]:
    """Map every key path of a composed YAML tree to its 1-based line number.

    Keys brought in by a merge key (``<<: *anchor``) are mapped at the level of the mapping that
    merges them, to the line of their definition, unless the mapping gives them itself.
    """
    if lines is None:
        lines = {prefix: node.start_mark.line + 1}
    if isinstance(node, yaml.MappingNode):
        merged = []
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                merged.extend(value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node])
                continue
            if not isinstance(key_node, yaml.ScalarNode):
                raise SpecError("a mapping key must be a plain value, not a list or mapping",
                                key=format_key(prefix) or None, line=key_node.start_mark.line + 1)
            loc = prefix + (key_node.value,)
            if key_node.value in seen:
                raise SpecError(f"duplicate key '{key_node.value}' (first given on line {seen[key_node.value]})",
                                key=format_key(loc), line=key_node.start_mark.line + 1)
            seen[key_node.value] = key_node.start_mark.line + 1
            lines[loc] = key_node.start_mark.line + 1
            _line_map(value_node, loc, lines)
        for source in merged:
            if isinstance(source, yaml.MappingNode):
                for key_node, value_node in source.value:
                    loc = prefix + (key_node.value,)
                    if loc not in lines:
                        lines[loc] = key_node.start_mark.line + 1
                        _line_map(value_node, loc, lines)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            loc = prefix + (index,)
            lines[loc] = item.start_mark.line + 1
            _line_map(item, loc, lines)
    return lines


def parse_yaml_text(text: str, source: str = "spec") -> tuple[Any, dict[Loc, int]]:
    """Parse YAML text once; return the data and the key-path -> line map.

    Refuses (SpecError) nesting deeper than :data:`MAX_DEPTH` and aliases expanding to more than
    :data:`MAX_EXPANDED_NODES` values, before anything is expanded.
    """
    rough = text.count(",") + text.count("\n") + text.count("- ")
    if rough > MAX_ITEMS:  # refused before the (slow, pure-Python) composition of the tree
        raise SpecError(f"{source} has about {rough:,} values or lines, more than the limit of {MAX_ITEMS:,}")
    loader = _LineLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise SpecError(f"{source} is nested too deeply") from None
        if node is None:
            return None, {}
        size = _expanded_size(node)
        if size > MAX_EXPANDED_NODES:
            raise SpecError(f"{source} holds more than {MAX_EXPANDED_NODES:,} values once its aliases are "
                            f"expanded", line=node.start_mark.line + 1)
        lines = _line_map(node)
        data = loader.construct_document(node)
    except SpecError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError(f"invalid YAML: {problem}", line=mark.line + 1 if mark else None) from None
    finally:
        loader.dispose()
    return data, lines


def read_yaml(path: str | Path, key: str | None = None, line: int | None = None,
              what: str = "spec file") -> tuple[Any, dict[Loc, int]]:
    """Read (bounded: a regular UTF-8 file of at most 1 MB) and parse a YAML file.

    Returns the data and the key-path -> line map; ``key``/``line`` name the spec key that gave
    ``path`` (for ``base.spec``) in the errors of reading it.
    """
    from bendact_cli.io.inputs import MAX_SPEC_BYTES, read_input_text

    path = Path(path)
    text = read_input_text(path, limit=MAX_SPEC_BYTES, what=what, key=key, line=line)
    try:
        return parse_yaml_text(text, source=what)
    except SpecError as exc:
        if key is None:
            raise
        where = f" line {exc.line}" if exc.line is not None else ""
        raise SpecError(f"{path}{where}: {exc.message}", key=key, line=line) from None


def _unwrap(annotation: Any) -> list[Any]:
    """Candidate classes behind Optional/Union/Annotated/list/dict annotations."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        out: list[Any] = []
        for arg in typing.get_args(annotation):
            out.extend(_unwrap(arg))
        return out
    if origin in (list, tuple, set, frozenset):
        args = typing.get_args(annotation)
        return [("item", a) for a in args[:1]]
    if origin is dict:
        args = typing.get_args(annotation)
        return [("item", args[1])] if len(args) == 2 else []
    return [annotation]


def _model_at(model: type[BaseModel], loc: Loc) -> list[type[BaseModel]]:
    """The model classes the value at ``loc`` may be validated as (best effort, for 'allowed keys')."""
    candidates: list[Any] = [model]
    for part in loc:
        step: list[Any] = []
        for cand in candidates:
            if isinstance(cand, tuple):  # ("item", annotation) of a list or dict
                step.extend(_unwrap(cand[1]))
            elif isinstance(cand, type) and issubclass(cand, BaseModel) and isinstance(part, str):
                field = cand.model_fields.get(part)
                if field is not None:
                    step.extend(_unwrap(field.annotation))
        candidates = step
    return [c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)]


_TAG_WORDS = {"int", "float", "str", "bool", "list", "dict", "tuple", "set", "none", "literal",
              "union", "is-instance", "lax-or-strict", "json-or-python", "chain", "nullable"}


def _is_union_tag(part: Any) -> bool:
    """A location element pydantic adds for a union branch or a validator wrapper (not a key)."""
    if not isinstance(part, str) or part == "":
        return False
    return ("[" in part or "(" in part or part.startswith(("function-", "lax-", "json-"))
            or part in _TAG_WORDS or part[:1].isupper())


def _clean_loc(loc: Loc, data: Any) -> Loc:
    """Drop pydantic's union-branch tags from ``loc`` so it follows the data."""
    out: list[Any] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif _is_union_tag(part):
            continue  # a union tag such as 'function-after[...]' or a class name: skip it
        else:
            out.append(part)  # a missing key: keep it, it is what the message is about
            node = None
    return tuple(out)


_RANK = {"value_error": 0, "assertion_error": 0, "missing": 1, "extra_forbidden": 1}


def _best_error(errors: list[dict], data: Any) -> tuple[dict, Loc, int]:
    """The error to show and the number of other distinct problems.

    Errors of the branches of one union value are alternatives, not separate problems: among
    those of the first reported value, the deepest (most specific branch) wins, then our own
    value errors (e.g. "'3 m' is a length") over pydantic's type complaints about the branch
    that did not apply ("Input should be a valid dictionary")."""
    cleaned = [(err, _clean_loc(tuple(err.get("loc", ())), data)) for err in errors]
    first_raw = tuple(errors[0].get("loc", ()))
    tag_at = next((i for i, part in enumerate(first_raw) if _is_union_tag(part)), None)
    if tag_at is None:
        best = cleaned[0]
        root = best[1]
    else:
        root = _clean_loc(first_raw[:tag_at], data)
        group = [c for c in cleaned if c[1][:len(root)] == root]
        best = min(group, key=lambda c: (-len(c[1]), _RANK.get(c[0].get("type", ""), 2)))
    others = {c[1] for c in cleaned if c[1][:len(root)] != root}
    return best[0], best[1], len(others)


def _message(error: dict, model: type[BaseModel], loc: Loc) -> str:
    kind = error.get("type", "")
    if kind == "extra_forbidden":
        allowed = sorted({name for m in _model_at(model, loc[:-1]) for name in m.model_fields})
        hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return f"unknown key{hint}"
    if kind == "missing":
        return "required key is missing"
    msg = error.get("msg", "invalid value")
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    bounds = {"greater_than_equal": ("ge", "greater than or equal to"), "greater_than": ("gt", "greater than"),
              "less_than_equal": ("le", "less than or equal to"), "less_than": ("lt", "less than")}
    if kind in bounds and isinstance((error.get("ctx") or {}).get(bounds[kind][0]), (int, float)):
        msg = f"Input should be {bounds[kind][1]} {error['ctx'][bounds[kind][0]]:g}"  # 1e-14, not 0.00000000000001
    if kind in ("greater_than_equal", "greater_than") and loc and str(loc[-1]).endswith("tol"):
        msg += " (a relative residual below about 1e-15 is out of reach of double precision)"
    return msg


def validate_data(data: Any, model: type[M], lines: dict[Loc, int] | None = None,
                  source: str = "spec") -> M:
    """Validate already-parsed data; raise :class:`SpecError` for the first error."""
    if not isinstance(data, dict):
        raise SpecError(f"{source} must be a mapping of keys to values, got {type(data).__name__}")
    lines = lines or {}
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        first, loc, n_more = _best_error(errors, data)
        message = _message(first, model, loc)
        named = re.match(r"^([A-Za-z_][\w]*(?:\.[A-Za-z_]\w*|\[\d+\])*): (.+)$", message)
        if named and first.get("type") == "value_error":
            # a model-level check that names the key it is about ("theory.rod: unknown rod ..."):
            # report that key and its line rather than the mapping that holds it
            inner = parse_key(named.group(1))
            full = loc + inner if loc + inner in lines else inner
            if full in lines or (loc + inner)[:-1] in lines:
                loc, message = (full if full in lines else loc + inner), named.group(2)
        elif first.get("type") == "value_error":
            # "theta_inflexion0 must be in (0, 180 deg)": a check that starts with the key it is about
            word = re.match(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*) ", message)
            if word and loc + parse_key(word.group(1)) in lines:
                loc = loc + parse_key(word.group(1))
        line = None
        for depth in range(len(loc), -1, -1):
            if loc[:depth] in lines:
                line = lines[loc[:depth]]
                break
        if n_more:
            message += f" (and {n_more} more error{'s' if n_more > 1 else ''})"
        raise SpecError(message, key=format_key(loc) or None, line=line) from None


# --------------------------------------------------------------------------- plausibility warnings


def _dimension_of(annotation: Any, metadata: tuple = ()) -> str | None:
    """The unit dimension a field's validators parse (``units._quantity``), through Optional/Annotated."""
    for item in metadata:
        func = getattr(item, "func", None)
        if getattr(func, "dimension", None):
            return func.dimension
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        args = typing.get_args(annotation)
        return _dimension_of(args[0], tuple(args[1:]))
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            found = _dimension_of(arg)
            if found:
                return found
    return None


def _items_annotation(annotation: Any, index: int) -> Any:
    """The annotation of item ``index`` of a list/tuple annotation (through Optional/Annotated/Union)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return _items_annotation(args[0], index)
    if origin in (typing.Union, types.UnionType):
        for arg in args:
            if typing.get_origin(arg) in (list, tuple) or typing.get_origin(arg) is typing.Annotated:
                found = _items_annotation(arg, index)
                if found is not None:
                    return found
        return None
    if origin is list and args:
        return args[0]
    if origin is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[index] if index < len(args) else None
    return None


def _is_bare_number(raw: Any) -> bool:
    if isinstance(raw, bool):
        return False
    if isinstance(raw, (int, float)):
        return True
    if isinstance(raw, str):
        try:
            float(raw.strip())
        except ValueError:
            return False
        return True
    return False


def plausibility_warnings(model: BaseModel, data: Any, lines: dict[Loc, int] | None = None) -> list[dict]:
    """Warnings for bare numbers (no unit written) implausible for their quantity.

    Walks the validated ``model`` beside the raw ``data``; a value whose field parses a physical
    dimension and whose raw value is a bare number outside :func:`units.plausible_range` gives
    ``{"key", "line", "value_si", "unit", "message"}``.  Not an error: the number is used as written."""
    from bendact_cli.spec.units import DIMENSIONS, implausible_bare_number

    lines = lines or {}
    found: list[dict] = []

    def visit(value: Any, raw: Any, annotation: Any, metadata: tuple, loc: Loc, field: str) -> None:
        if isinstance(value, BaseModel):
            if isinstance(raw, dict):
                for name, info in type(value).model_fields.items():
                    if name in raw:
                        visit(getattr(value, name), raw[name], info.annotation, tuple(info.metadata),
                              loc + (name,), name)
        elif isinstance(value, (list, tuple)) and isinstance(raw, list) and len(raw) == len(value):
            for i, (v, r) in enumerate(zip(value, raw)):
                visit(v, r, _items_annotation(annotation, i), (), loc + (i,), field)
        elif isinstance(value, float) and _is_bare_number(raw):
            dimension = _dimension_of(annotation, metadata)
            if dimension is None or float(str(raw).strip()) != value:
                return
            text = implausible_bare_number(value, dimension, field)
            if text:
                found.append({"key": format_key(loc), "line": line_of(format_key(loc), lines),
                              "value_si": value, "unit": DIMENSIONS[dimension][1], "message": text})

    if isinstance(data, dict):
        visit(model, data, type(model), (), (), "")
    return found


def input_units(model: BaseModel) -> dict[str, str]:
    """SI unit of every quantity field of a validated spec, by dotted key without list indices
    (``rod.material.E`` -> ``Pa``, ``rods.section.E`` for every rod): what the run report needs to
    show the inputs in engineering units."""
    from bendact_cli.spec.units import DIMENSIONS

    units: dict[str, str] = {}

    def visit(value: Any, annotation: Any, metadata: tuple, key: str) -> None:
        if isinstance(value, BaseModel):
            for name, info in type(value).model_fields.items():
                visit(getattr(value, name), info.annotation, tuple(info.metadata), f"{key}.{name}" if key else name)
            return
        if isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                visit(item, _items_annotation(annotation, i), (), key)
            return
        dimension = _dimension_of(annotation, metadata)
        if dimension is not None and dimension in DIMENSIONS and key not in units:
            units[key] = DIMENSIONS[dimension][1]

    visit(model, type(model), (), "")
    return units


#: Warnings of the spec the running command loaded (``result.json`` records them under ``warnings``).
_SPEC_WARNINGS: list[dict] = []
#: Called with each warning's one-line text as it is found (the command layer prints it on stderr).
WARNING_HANDLER: list = [None]


def spec_warnings() -> list[dict]:
    """Warnings of the loaded spec (see :func:`plausibility_warnings`)."""
    return list(_SPEC_WARNINGS)


def _warn(items: list[dict]) -> None:
    _SPEC_WARNINGS.extend(items)
    if WARNING_HANDLER[0] is not None:
        for item in items:
            where = item["key"] + (f" (line {item['line']})" if item["line"] is not None else "")
            WARNING_HANDLER[0](f"{where}: {item['message']}")


#: Line map of the spec the running command loaded: checks made after validation (in the
#: command layer or an engine) raise errors with a key only; the command layer looks its line up here.
_SPEC_LINES: dict[Loc, int] = {}


def remember_lines(lines: dict[Loc, int] | None) -> None:
    """Make ``lines`` the line map used by :func:`line_of` (``None`` forgets it and the warnings)."""
    _SPEC_LINES.clear()
    if lines is None:
        _SPEC_WARNINGS.clear()
    if lines:
        _SPEC_LINES.update(lines)


def parse_key(key: str) -> Loc:
    """``"rods[0].section.E"`` -> ``("rods", 0, "section", "E")`` (inverse of :func:`format_key`)."""
    import re

    return tuple(int(index) if index else name for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", key))


def spec_error_at(message: str, loc: Loc, lines: dict[Loc, int]) -> SpecError:
    """A SpecError for ``loc`` with the YAML line of its deepest part present in ``lines``."""
    line = next((lines[loc[:depth]] for depth in range(len(loc), -1, -1) if loc[:depth] in lines), None)
    return SpecError(message, key=format_key(loc), line=line)


def line_of(key: str | None, lines: dict[Loc, int] | None = None) -> int | None:
    """YAML line of ``key`` (or of its deepest part given in the spec) in the remembered spec."""
    if not key:
        return None
    lines = _SPEC_LINES if lines is None else lines
    loc = parse_key(key)
    for depth in range(len(loc), 0, -1):
        if loc[:depth] in lines:
            return lines[loc[:depth]]
    return None


def load_spec(path: str | Path, model: type[M]) -> M:
    """Read and validate the YAML spec at ``path`` as ``model`` (its line map is remembered for
    :func:`line_of`)."""
    data, lines = read_yaml(path)
    remember_lines(lines)
    if data is None:
        raise SpecError(f"spec file {path} is empty")
    spec = validate_data(data, model, lines, source=f"spec file {path}")
    _warn(plausibility_warnings(spec, data, lines))
    return spec
