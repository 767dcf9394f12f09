"""Load a YAML spec into a pydantic model, with errors that name the key path and line.

``load_spec(path, Model)`` reads the file, rejects duplicate keys, validates the
data and raises :class:`~bendact_cli.errors.SpecError` whose one-line message
reads, for instance::

    rods[0].n_elements (line 7): Input should be greater than or equal to 1
"""

from __future__ import annotations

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


class _LineLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise SpecError(f"duplicate key '{key}' (first given on line {seen[key]})",
                            line=key_node.start_mark.line + 1)
        seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _line_map(node: yaml.Node, prefix: Loc = (), lines: dict[Loc, int] | None = None) -> dict[Loc, int]:
    """Map every key path of a composed YAML tree to its 1-based line number."""
    if lines is None:
        lines = {prefix: node.start_mark.line + 1}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            loc = prefix + (key_node.value,)
            lines[loc] = key_node.start_mark.line + 1
            _line_map(value_node, loc, lines)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            loc = prefix + (index,)
            lines[loc] = item.start_mark.line + 1
            _line_map(item, loc, lines)
    return lines


def read_yaml(path: str | Path) -> tuple[Any, dict[Loc, int]]:
    """Parse a YAML file; return the data and the key-path -> line map."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(f"spec file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"cannot read spec file {path}: {exc}") from None
    try:
        node = yaml.compose(text, Loader=_LineLoader)
        data = yaml.load(text, Loader=_LineLoader)
    except SpecError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError(f"invalid YAML: {problem}", line=mark.line + 1 if mark else None) from None
    lines = _line_map(node) if node is not None else {}
    return data, lines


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
        elif isinstance(node, (dict, list)):
            # a union tag such as 'function-after[...]' or a class name: skip it
            if isinstance(part, str) and (part not in ("",) and ("[" in part or part[:1].isupper()
                                                                 or "-" in part)):
                continue
            out.append(part)  # a missing key: keep it, it is what the message is about
            node = None
        else:
            out.append(part)
            node = None
    return tuple(out)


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
        first = errors[0]
        loc = _clean_loc(tuple(first.get("loc", ())), data)
        line = None
        for depth in range(len(loc), -1, -1):
            if loc[:depth] in lines:
                line = lines[loc[:depth]]
                break
        message = _message(first, model, loc)
        if len(errors) > 1:
            message += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
        raise SpecError(message, key=format_key(loc) or None, line=line) from None


def load_spec(path: str | Path, model: type[M]) -> M:
    """Read and validate the YAML spec at ``path`` as ``model``."""
    data, lines = read_yaml(path)
    if data is None:
        raise SpecError(f"spec file {path} is empty")
    return validate_data(data, model, lines, source=f"spec file {path}")
