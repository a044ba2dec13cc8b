"""What the scenario and sweep documents share: the strict base model, the schema version, reading
a TOML file (`cosim.document_files`) and turning pydantic's validation errors into one message
naming the file and key.

Every problem is one `ScenarioError` (exit status 2 at the CLI); pydantic's own wording and
tracebacks never reach the user.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Final

from pydantic import BaseModel, ConfigDict, ValidationError

from cosim.document_files import (  # noqa: F401  (reading is re-exported: the sweep format uses it too)
    MAX_DEPTH,
    MAX_FILE_BYTES,
    cap,
    check_depth,
    read_text,
    read_toml,
)

SCHEMA_VERSION: Final = 1  # of both formats (docs/scenario-format.md, docs/sweep-format.md)
MAX_PROBLEMS = 10  # validation problems listed in one message (then "… and N more")


class Strict(BaseModel):
    """Base of every document table: unknown keys rejected, no silent type coercion, no inf/nan,
    immutable. Validators are built when first used (`defer_build`), not at import: a run validates
    through its document's root model only, and building every table's own validator at import cost
    ~0.1 s of each process."""

    model_config = ConfigDict(
        extra="forbid",
        frozen=True,
        strict=True,
        populate_by_name=True,
        allow_inf_nan=False,
        defer_build=True,
    )


# ---------------------------------------------------------------------------------------------
# error messages


class ErrorFormat:
    """Validation errors of one document model as messages naming the dotted key.

    `tags` are the labels of the model's tagged unions (`Discriminator` + `Tag`) by the index of
    the member they select; pydantic puts them in error locations, the user never wrote them.
    `strip(loc)` says which of them to drop from a location (some are also ordinary keys).
    """

    def __init__(self, model: type[BaseModel], tags: Mapping[str, int], root: str):
        self.model, self.tags, self.root = model, dict(tags), root

    def strip(self, loc: tuple) -> tuple:
        """The location as the user wrote it: union tags and validator labels dropped."""
        return tuple(
            i for i in loc if not (i in self.tags or (isinstance(i, str) and i.startswith("function-")))
        )

    def message(
        self, exc: ValidationError, where: str, prefix: str = "", model: type[BaseModel] | None = None
    ) -> str:
        """One message: `where: key: problem`, or `where: N problems:` and one line each."""
        model = model or self.model
        errors = exc.errors(include_url=False)
        lines = list(dict.fromkeys(cap(self._describe(err, prefix, model)) for err in errors))
        if len(lines) == 1:
            return f"{where}: {lines[0]}"
        more = f"\n  … and {len(lines) - MAX_PROBLEMS} more" if len(lines) > MAX_PROBLEMS else ""
        return (
            f"{where}: {len(lines)} problems:\n"
            + "\n".join(f"  {line}" for line in lines[:MAX_PROBLEMS])
            + more
        )

    def _describe(self, err: Any, prefix: str, model: type[BaseModel]) -> str:
        loc = self.strip(err["loc"])
        kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
        if kind == "value_error" or kind == "assertion_error":
            text = str(ctx.get("error", err["msg"]))
            head, sep, rest = text.partition(": ")
            if sep and _looks_like_key(head):
                return f"{prefix}{dotted(loc + tuple(_split_key(head)))}: {rest}"
            return f"{prefix}{dotted(loc) or self.root}: {text}"
        key = f"{prefix}{dotted(loc) or self.root}"
        if kind == "extra_forbidden":
            raw = tuple(i for i in err["loc"] if not (isinstance(i, str) and i.startswith("function-")))
            allowed = self.allowed_keys(model, raw[:-1])
            hint = f"; expected one of: {', '.join(allowed)}" if allowed else ""
            return f"{key}: unknown key{hint}"
        if kind == "missing":
            return f"{key}: required key missing"
        expected = _EXPECTED.get(kind)
        if expected is None:
            expected = err["msg"][0].lower() + err["msg"][1:]
        else:
            count = ctx.get("min_length", ctx.get("max_length"))
            expected = expected.format(
                entries="entry" if count == 1 else "entries",
                **{k: v if isinstance(v, str) else _show(v) for k, v in ctx.items()},
            )
        if kind in ("model_type", "dict_type", "model_attributes_type"):
            return f"{key}: expected a table, got {_show(value)}"
        return f"{key}: {expected}, got {_show(value)}"

    def allowed_keys(self, model: type[BaseModel], loc: tuple) -> list[str]:
        """Keys accepted by the table at `loc`, found by walking the schema's type annotations."""
        current: Any = model
        for item in loc:
            current = self._step(current, item)
            if current is None:
                return []
        found = _as_model(current)
        if found is None:
            return []
        return [f.alias or name for name, f in found.model_fields.items() if name not in ("disabled",)]

    def _step(self, tp: Any, item: Any) -> Any:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if not isinstance(item, str):
                return None
            for name, f in tp.model_fields.items():
                if item in (name, f.alias):
                    return f.annotation
            return None
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            return self._step(typing.get_args(tp)[0], item)
        if origin in (list, tuple) and isinstance(item, int):
            return typing.get_args(tp)[0]
        if origin is dict and isinstance(item, str):
            return typing.get_args(tp)[1]
        if origin in (typing.Union, types.UnionType):
            members = [
                typing.get_args(a)[0] if typing.get_origin(a) is typing.Annotated else a
                for a in typing.get_args(tp)
            ]
            if item in self.tags:  # a tagged union: the member the tag selects
                return members[min(self.tags[item], len(members) - 1)]
            for member in members:
                found = self._step(member, item)
                if found is not None:
                    return found
        return None


_EXPECTED = {
    "greater_than": "expected a number > {gt}",
    "greater_than_equal": "expected a number >= {ge}",
    "less_than": "expected a number < {lt}",
    "less_than_equal": "expected a number <= {le}",
    "float_type": "expected a number",
    "float_parsing": "expected a number",
    "int_type": "expected an integer",
    "int_from_float": "expected an integer",
    "string_type": "expected a string",
    "bool_type": "expected true or false",
    "list_type": "expected an array",
    "literal_error": "expected {expected}",
    "string_pattern_mismatch": "expected a string matching {pattern}",
    "string_too_short": "expected a non-empty string",
    "too_short": "expected at least {min_length} {entries}",
    "too_long": "expected at most {max_length} {entries}",
    "finite_number": "expected a finite number",
}


def _show(value: Any) -> str:
    if isinstance(value, float) and math.isfinite(value):
        return repr(value)
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def dotted(loc: tuple) -> str:
    """`("vehicle", 0, "speed")` -> `vehicle[0].speed`; a key holding dots is quoted (`grid."a.b"`)."""
    text = ""
    for item in loc:
        if isinstance(item, int):
            text += f"[{item}]"
            continue
        name = f'"{item}"' if "." in str(item) else str(item)
        text += f".{name}" if text else name
    return text


def _looks_like_key(text: str) -> bool:
    return bool(text) and all(
        part.replace("_", "a").replace("[", "").replace("]", "").isalnum() for part in text.split(".")
    )


def _split_key(text: str) -> list:
    parts: list = []
    for piece in text.split("."):
        name, _, rest = piece.partition("[")
        parts.append(name)
        while rest:
            index, _, rest = rest.partition("]")
            parts.append(int(index) if index.isdigit() else index)
            rest = rest.lstrip("[")
    return parts


def _as_model(tp: Any) -> type[BaseModel] | None:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _as_model(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        # a tagged union after the tag was stripped: report the first member's keys
        for arg in typing.get_args(tp):
            model = _as_model(arg)
            if model is not None:
                return model
        return None
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return tp
    return None
