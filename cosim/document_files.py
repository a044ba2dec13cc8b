"""Reading a document file (scenario or sweep): TOML of bounded size and nesting, one `ScenarioError`
per problem. Apart from the schemas (`cosim.documents`): a file that cannot be read is reported
before pydantic and the schema models are imported.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import tomllib

from cosim.errors import ScenarioError

MAX_FILE_BYTES = 1_000_000  # a document is a few kB; this bounds parsing time and memory
MAX_DEPTH = 16  # tables in tables; the schemas themselves nest at most 6 deep


def read_toml(path: Path, label: str, what: str) -> dict[str, Any]:
    """The parsed TOML file at `path` (`what`: "scenario file", "sweep file"), nested at most MAX_DEPTH."""
    try:
        doc = tomllib.loads(read_text(path, label, what))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: not valid TOML: {cap(str(exc))}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: not valid TOML: arrays or tables nested too deeply") from None
    check_depth(doc, label)
    return doc


def read_text(path: Path, label: str, what: str) -> str:
    """The file's text: a regular file of at most MAX_FILE_BYTES, UTF-8 with or without a BOM."""
    try:
        if not path.exists():
            raise ScenarioError(f"{label}: {what} not found")
        if not path.is_file():
            raise ScenarioError(f"{label}: not a regular file")
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(
            f"{label}: the file is larger than {MAX_FILE_BYTES // 1000} kB; a {what.split()[0]} is "
            f"a few kB (is this the right file?)"
        )
    try:
        return data.decode("utf-8-sig")  # a byte-order mark, as some editors write, is accepted
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{label}: not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r})"
        ) from None


def check_depth(doc: Any, label: str) -> None:
    """Refuse documents nested deeper than MAX_DEPTH (checked without recursion)."""
    stack = [(doc, 0)]
    while stack:
        value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ScenarioError(
                f"{label}: tables or arrays nested more than {MAX_DEPTH} deep; no document "
                f"key is nested that deep"
            )
        if isinstance(value, dict):
            stack += [(v, depth + 1) for v in value.values()]
        elif isinstance(value, list):
            stack += [(v, depth + 1) for v in value]


def cap(text: str, limit: int = 300) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
