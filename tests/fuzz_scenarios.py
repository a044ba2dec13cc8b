"""A seeded fuzzer over the bundled scenarios: mutate keys and values, run `cosim check`/`run`.

Each mutation takes one bundled scenario, changes one thing (a value to an extreme or a wrong
type, a key removed or added, a table file replaced by garbage, the output folder pointed at a
non-directory) and writes the document back as TOML. The outcome of the CLI is classified as
`ok` (exit 0), `error` (exit 2 with a message) or `traceback` (anything else: an uncaught
exception, another exit status). Run as a script to count outcomes:

    python tests/fuzz_scenarios.py check 510 --seed 13
    python tests/fuzz_scenarios.py run 110 --seed 14
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import random
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import tomllib

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
# cheap enough to run (about 1000 steps); the others are only checked
RUNNABLE = ("quickstart.toml", "yang_yau_1997.toml")

SPECIAL_NUMBERS: list[Any] = [
    math.inf,
    -math.inf,
    math.nan,
    0,
    0.0,
    -0.0,
    -1,
    -1.5,
    5e-324,
    1e-12,
    1e-300,
    1e308,
    -1e308,
    10**12,
    10**18,
    2**63 - 1,
    -(2**63),
    1.5,
    3,
    7.3e5,
]
WRONG_TYPES: list[Any] = [True, "x", "", [], [1.0, math.nan], {}, {"a": 1}, "a" * 5000, [[1.0]]]
PATHS = [
    "/dev/null",
    "/proc/self",
    "/proc/self/mem",
    "nonexistent.csv",
    "",
    "/",
    "/etc",
    "../../../../etc/passwd",
    "\u00e9\u00e8.csv",
]
TABLE_CONTENTS = [
    "",
    "x,r\n",
    "1,2\nnan,3\n",
    "0,0\n1,inf\n",
    "\x00\xff\xfe garbage",
    "1;2\n3;4\n",
    "0,0\n0,1\n",
    "a,b\nc,d\n",
    "0\n10\n20\n",
    "0\n5\nnan\n20\n",
    "1e400,1\n2,2\n",
    "0,0\n" * 3,
]
# keys the schema knows, set (or added) directly: a fuzzer that only walks the files rarely hits them
KNOWN_KEYS = [
    ("simulation", "dt"),
    ("simulation", "start_time"),
    ("simulation", "end_time"),
    ("simulation", "free_vibration"),
    ("bridge", "parameters", "EI"),
    ("bridge", "parameters", "span_length"),
    ("bridge", "parameters", "mass_per_length"),
    ("bridge", "parameters", "n_elements"),
    ("bridge", "parameters", "damping_ratio"),
    ("track", "approach_length"),
    ("track", "exit_length"),
    ("vehicle", 0, "speed"),
    ("vehicle", 0, "acceleration"),
    ("vehicle", 0, "front_axle_start"),
    ("vehicle", 0, "axle_offsets", 0),
    ("vehicle", 0, "parameters", "body_mass"),
    ("vehicle", 0, "parameters", "suspension_stiffness"),
    ("vehicle", 0, "parameters", "gravity"),
    ("coupling", "relaxation"),
    ("coupling", "compatibility_tol"),
    ("coupling", "max_iterations"),
    ("coupling", "iqn_filter"),
    ("coupling", "tolerances", "force", "atol"),
    ("output", "decimation"),
]
UNKNOWN_KEYS = ["colour", "dtt", "n_element", "speedd", "x" * 300, "1", "end-time"]


def toml_value(value: Any) -> str:
    """One TOML value, tables and arrays of tables written inline."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")


def toml_key(key: str) -> str:
    bare = key and all(c.isalnum() or c in "_-" for c in key) and key.isascii()
    return key if bare else json.dumps(key)


def toml_dumps(doc: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in doc.items())


def leaves(doc: Any, path: tuple = ()) -> list[tuple]:
    """Paths to every value (tables and arrays included) below the root."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        out.append(path + (key,))
        out += leaves(value, path + (key,))
    return out


def get(doc: Any, path: tuple) -> Any:
    for key in path:
        doc = doc[key]
    return doc


def put(doc: Any, path: tuple, value: Any) -> None:
    get(doc, path[:-1])[path[-1]] = value


def mutate(doc: dict, rng: random.Random, workdir: Path) -> str:
    """Change one thing in `doc` (in place); return what was done."""
    roll = rng.random()
    if roll < 0.35:
        path = rng.choice(KNOWN_KEYS)
        try:
            parent = get(doc, path[:-1])
        except (KeyError, IndexError, TypeError):
            return "skip"
        if not isinstance(parent, (dict, list)) or (isinstance(parent, list) and len(parent) <= path[-1]):
            return "skip"
        new = rng.choice(SPECIAL_NUMBERS + [[math.inf], [math.nan], [1e308]])
        parent[path[-1]] = new
        if path[-1] == "end_time":
            doc["simulation"].pop("end", None)
            doc["simulation"].pop("free_vibration", None)
        return f"{path} = {new!r:.40}"
    paths = leaves(doc)
    path = rng.choice(paths)
    value = get(doc, path)
    name = path[-1]
    roll = rng.random()
    if isinstance(name, str) and name in ("file", "mesh_file") or (roll < 0.06 and "track" in doc):
        # a table file with bad content, referenced where the scenario reads one
        table = workdir / f"table_{rng.randrange(10**6)}.csv"
        table.write_bytes(rng.choice(TABLE_CONTENTS).encode("utf-8", "surrogateescape"))
        where = rng.choice([("track", "irregularity"), ("track", "ballast"), ("bridge", "parameters")])
        target = doc.setdefault(where[0], {})
        if not isinstance(target, dict):
            return "skip"
        target = target.setdefault(where[1], {})
        if not isinstance(target, dict):
            return "skip"
        if where[1] == "parameters":
            target["mesh_file"] = str(table)
        else:
            target.clear()
            target.update(kind="table", file=str(table))
        return f"{'.'.join(where)} table file {table.read_bytes()[:40]!r}"
    if roll < 0.1:
        doc.setdefault("output", {})
        if isinstance(doc["output"], dict):
            doc["output"]["folder"] = rng.choice(PATHS[:4] + [str(workdir / "file_not_dir")])
            (workdir / "file_not_dir").write_text("x")
            return f"output.folder = {doc['output']['folder']}"
    if roll < 0.18:
        parent = get(doc, path[:-1])
        if isinstance(parent, dict):
            del parent[name]
            return f"del {path}"
    if roll < 0.25:
        parent = get(doc, path[:-1]) if isinstance(value, (int, float, str, bool)) else value
        if isinstance(parent, dict):
            key = rng.choice(UNKNOWN_KEYS)
            parent[key] = rng.choice(SPECIAL_NUMBERS)
            return f"add {path[:-1]}.{key[:20]}"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if roll < 0.75:
            new = rng.choice(SPECIAL_NUMBERS)
        elif roll < 0.9:
            new = value * 10.0 ** rng.randint(-310, 310) if value else 10.0 ** rng.randint(-310, 310)
        else:
            new = rng.choice(WRONG_TYPES)
        put(doc, path, new)
        return f"{path} = {new!r:.40}"
    if isinstance(value, list):
        choice = rng.randrange(4)
        if choice == 0:
            put(doc, path, [])
        elif choice == 1 and value:
            put(doc, path, value + [rng.choice(SPECIAL_NUMBERS)] * rng.randint(1, 10))
        elif choice == 2 and value and not isinstance(value[0], dict):
            put(doc, path, [rng.choice(SPECIAL_NUMBERS) for _ in value])
        else:
            put(doc, path, rng.choice(SPECIAL_NUMBERS + WRONG_TYPES))
        return f"{path} list mutated"
    new = rng.choice(SPECIAL_NUMBERS + WRONG_TYPES + PATHS)
    put(doc, path, new)
    return f"{path} = {new!r:.40}"


def bases(names: tuple[str, ...] | None = None) -> list[tuple[str, dict]]:
    files = sorted(SCENARIOS.glob("*.toml")) if names is None else [SCENARIOS / n for n in names]
    return [(f.name, tomllib.loads(f.read_text(encoding="utf-8"))) for f in files]


def documents(
    seed: int, n: int, workdir: Path, names: tuple[str, ...] | None = None
) -> Iterator[tuple[str, Path, str]]:
    """`n` mutated scenario files in `workdir` (relative paths resolved against scenarios/)."""
    rng = random.Random(seed)
    pool = bases(names)
    made = 0
    while made < n:
        base_name, base = rng.choice(pool)
        doc = copy.deepcopy(base)
        what = mutate(doc, rng, workdir)
        if what == "skip":
            continue
        _output_inside(doc, workdir)
        path = workdir / f"fuzz_{made:04d}.toml"
        path.write_text(toml_dumps(doc), encoding="utf-8")
        made += 1
        yield base_name, path, what


def _output_inside(doc: dict, workdir: Path) -> None:
    """A relative output folder lands in `workdir`, never in the source tree's scenarios/."""
    output = doc.get("output")
    if (
        isinstance(output, dict)
        and isinstance(output.get("folder"), str)
        and not output["folder"].startswith("/")
    ):
        output["folder"] = str((workdir / output["folder"]).resolve())


def outcome(argv: list[str]) -> tuple[str, str]:
    """Run the CLI in-process: ('ok'|'error'|'traceback', the text it printed or the traceback)."""
    from cosim.cli import main

    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        return "traceback", traceback.format_exc()
    text = err.getvalue() or out.getvalue()
    if code == 0:
        return "ok", text
    if code == 2 and text.strip() and "Traceback" not in text:
        return "error", text
    return "traceback", f"exit {code}: {text}"


def main(argv: list[str] | None = None) -> int:
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["check", "run"])
    parser.add_argument("n", type=int)
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("--show", action="store_true", help="print every traceback")
    args = parser.parse_args(argv)
    counts = {"ok": 0, "error": 0, "traceback": 0}
    longest = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        names = RUNNABLE if args.command == "run" else None
        for base, path, what in documents(args.seed, args.n, work, names):
            extra = ["--no-plots", "--no-progress", "-o", str(work / "out")] if args.command == "run" else []
            if args.command == "run" and "output.folder" in what:
                extra = ["--no-plots", "--no-progress"]
            kind, text = outcome([args.command, str(path), *extra])
            counts[kind] += 1
            longest = max(longest, len(text))
            if kind == "traceback":
                last = text.strip().splitlines()[-1] if text.strip() else ""
                print(f"TRACEBACK {base}: {what}: {last[:200]}", flush=True)
                if args.show:
                    print(text)
    print(
        json.dumps(
            {"command": args.command, "n": args.n, "seed": args.seed, **counts, "longest_message": longest}
        )
    )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
