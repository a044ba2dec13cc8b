"""Inputs that cannot be run: `cosim check` exits 2 with one message naming the file and the key.

Every case here is one the issue's fuzzing found (a traceback, or accepted by `check` and failing
later without naming a key). The check path is called in-process (`cosim.cli.main`).
"""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path

import pytest
import tomllib
from fuzz_scenarios import outcome, toml_dumps

ROOT = Path(__file__).resolve().parents[2]
BASE = tomllib.loads((ROOT / "scenarios" / "quickstart.toml").read_text(encoding="utf-8"))
EXAMPLE2 = tomllib.loads((ROOT / "scenarios" / "paper_example2.toml").read_text(encoding="utf-8"))


def write(tmp_path: Path, doc: dict, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(toml_dumps(doc), encoding="utf-8")
    return path


def check(path: Path) -> tuple[str, str]:
    return outcome(["check", str(path)])


def variant(edit) -> dict:
    doc = copy.deepcopy(BASE)
    doc["output"]["folder"] = None
    del doc["output"]["folder"]
    edit(doc)
    return doc


def end_time(doc: dict, value: float = 1.0) -> None:
    doc["simulation"].pop("end")
    doc["simulation"].pop("free_vibration")
    doc["simulation"]["end_time"] = value


CASES = {
    # name: (edit, key the message must name)
    "end_time inf": (lambda d: end_time(d, math.inf), "simulation.end_time"),
    "start_time -inf": (
        lambda d: (end_time(d), d["simulation"].update(start_time=-math.inf)),
        "simulation.start_time",
    ),
    "dt 5e-324": (lambda d: d["simulation"].update(dt=5e-324), "simulation.dt"),
    "dt 1e-12": (lambda d: d["simulation"].update(dt=1e-12), "simulation.dt"),
    "free_vibration inf": (
        lambda d: d["simulation"].update(free_vibration=math.inf),
        "simulation.free_vibration",
    ),
    "free_vibration 1e308": (lambda d: d["simulation"].update(free_vibration=1e308), "simulation.dt"),
    "acceleration nan": (lambda d: d["vehicle"][0].update(acceleration=math.nan), "vehicle[0].acceleration"),
    "acceleration -inf": (
        lambda d: d["vehicle"][0].update(acceleration=-math.inf),
        "vehicle[0].acceleration",
    ),
    "speed inf": (lambda d: d["vehicle"][0].update(speed=math.inf), "vehicle[0].speed"),
    "axle offset nan": (
        lambda d: d["vehicle"][0].update(axle_offsets=[math.nan]),
        "vehicle[0].axle_offsets[0]",
    ),
    "axle offset -inf": (
        lambda d: d["vehicle"][0].update(axle_offsets=[-math.inf]),
        "vehicle[0].axle_offsets[0]",
    ),
    "EI inf": (lambda d: d["bridge"]["parameters"].update(EI=[math.inf]), "bridge.parameters.EI[0]"),
    "EI -inf": (lambda d: d["bridge"]["parameters"].update(EI=-math.inf), "bridge.parameters.EI"),
    # finite, but the element matrices (EI / l^3) or K + 4/h^2 M overflow float64
    "EI 1e308": (lambda d: d["bridge"]["parameters"].update(EI=1e308), "bridge.parameters.EI"),
    "mass 1e308": (
        lambda d: d["bridge"]["parameters"].update(mass_per_length=1e308),
        "bridge.parameters.mass_per_length",
    ),
    "span 1e308": (lambda d: d["bridge"]["parameters"].update(span_length=[1e308]), "simulation.dt"),
    "n_elements 1e12": (
        lambda d: d["bridge"]["parameters"].update(n_elements=10**12),
        "bridge.parameters.n_elements",
    ),
    "body mass nan": (
        lambda d: d["vehicle"][0]["parameters"].update(body_mass=math.nan),
        "vehicle[0].parameters.body_mass",
    ),
    "tolerance inf": (
        lambda d: d["coupling"].update(compatibility_tol=math.inf),
        "coupling.compatibility_tol",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_unrunnable_numbers_exit_2_naming_file_and_key(tmp_path, name):
    edit, key = CASES[name]
    path = write(tmp_path, variant(edit))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kind, text = check(path)
    assert kind == "error", text
    assert str(path) in text and key in text, text
    assert "Traceback" not in text and len(text) < 2500
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []


def test_the_step_limit_names_the_number_of_steps(tmp_path):
    path = write(tmp_path, variant(lambda d: d["simulation"].update(dt=1e-12)))
    kind, text = check(path)
    assert kind == "error" and "1e+12 steps" in text and "at most 1e+08" in text, text


def test_a_case_override_is_checked_too(tmp_path):
    doc = copy.deepcopy(EXAMPLE2)
    doc["case"][1]["simulation"] = {"end_time": math.inf}
    path = write(tmp_path, doc)
    kind, text = check(path)
    assert kind == "error" and "case[1] (moving_mass)" in text and "simulation.end_time" in text, text


@pytest.mark.parametrize(
    "content, expect",
    [
        ("0\n12.5\nnan\n25\n", "non-finite"),
        ("\x00\x01garbage\xff\nmore garbage\n", "not a row of numbers"),
        ("", "holds no rows"),
        ("0\n30\n25\n", "strictly increasing"),
        ("0\n10\n", "from 0 to the bridge length"),
    ],
)
def test_bad_mesh_files_are_refused_by_check(tmp_path, content, expect):
    mesh = tmp_path / "mesh.csv"
    mesh.write_bytes(content.encode("utf-8", "surrogateescape"))
    path = write(tmp_path, variant(lambda d: d["bridge"]["parameters"].update(mesh_file=str(mesh))))
    kind, text = check(path)
    assert kind == "error" and "bridge.parameters.mesh_file" in text and expect in text, text


@pytest.mark.parametrize(
    "table, content, expect",
    [
        ("irregularity", "x,r\n0,0\n1,nan\n", "non-finite"),
        ("irregularity", "x,r\n0,0\n", "at least two rows"),
        ("irregularity", "1;2\n3;4\n5;6\n", "not a row of numbers"),
        ("ballast", "x,kb\n0,1e8\n10,-1\n", "stiffness must be positive"),
        ("ballast", "x,kb\n0,1e8\n1e400,1e8\n", "non-finite"),
    ],
)
def test_bad_tables_are_refused_by_check(tmp_path, table, content, expect):
    csv = tmp_path / "table.csv"
    csv.write_text(content)

    def edit(d):
        d["track"] = {table: {"kind": "table", "file": str(csv)}}

    path = write(tmp_path, variant(edit))
    kind, text = check(path)
    assert kind == "error" and f"track.{table}.file" in text and expect in text, text


@pytest.mark.parametrize("folder", ["/dev/null", "/proc/self", "/dev/null/sub", "FILE"])
def test_output_folders_that_are_not_writable_directories(tmp_path, folder):
    if folder == "FILE":
        folder = str(tmp_path / "a_file")
        Path(folder).write_text("x")
    path = write(tmp_path, variant(lambda d: d["output"].update(folder=folder)))
    shown = str(Path(folder).resolve())  # the loader resolves paths (/proc/self -> /proc/<pid>)
    kind, text = check(path)
    assert kind == "error" and "output.folder" in text and shown.rsplit("/", 1)[0] in text, text
    kind, text = outcome(["run", str(path), "--no-progress", "--no-plots"])
    assert kind == "error" and "output.folder" in text, text


def test_run_refuses_an_unwritable_output_option(tmp_path):
    path = write(tmp_path, variant(lambda d: None))
    kind, text = outcome(["run", str(path), "-o", "/proc/self", "--no-progress", "--no-plots"])
    assert kind == "error" and "/proc/self" in text and "--output" in text, text


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + (ROOT / "scenarios" / "quickstart.toml").read_bytes())
    kind, text = check(path)
    assert kind == "ok", text


def test_a_huge_file_of_unknown_keys_is_refused_quickly_with_a_short_message(tmp_path):
    path = tmp_path / "huge.toml"
    path.write_text(toml_dumps(BASE) + "".join(f"unknown_{k} = {k}\n" for k in range(200_000)))
    assert path.stat().st_size > 2_000_000
    kind, text = check(path)
    assert kind == "error" and str(path) in text and "larger than" in text and len(text) < 500, text


def test_many_unknown_keys_give_a_capped_message(tmp_path):
    doc = copy.deepcopy(BASE)
    doc.update({f"unknown_{k}": k for k in range(5000)})
    path = write(tmp_path, doc)
    kind, text = check(path)
    assert kind == "error" and "5000 problems" in text and "and 4990 more" in text, text
    assert len(text) < 2500


def test_a_long_value_is_shown_shortened(tmp_path):
    path = write(tmp_path, variant(lambda d: d["coupling"].update(scheme="x" * 100_000)))
    kind, text = check(path)
    assert kind == "error" and "coupling.scheme" in text and len(text) < 1000, text


@pytest.mark.parametrize("depth", [40, 5000])
def test_deep_nesting_is_refused(tmp_path, depth):
    path = tmp_path / "deep.toml"
    path.write_text(toml_dumps(BASE) + "x = " + "[" * depth + "]" * depth + "\n")
    kind, text = check(path)
    assert kind == "error" and str(path) in text and "nested" in text, text


def test_a_dict_scenario_nested_too_deeply_is_refused():
    from cosim.errors import ScenarioError
    from cosim.scenario.loader import load_scenario

    doc = copy.deepcopy(BASE)
    inner: list = []
    doc["x"] = inner
    for _ in range(3000):
        inner.append([])
        inner = inner[0]
    with pytest.raises(ScenarioError, match="nested more than"):
        load_scenario(doc)


@pytest.mark.parametrize("target", ["/dev/zero", "DIR", "BINARY"])
def test_a_scenario_path_that_is_not_a_text_file(tmp_path, target):
    if target == "DIR":
        target = str(tmp_path)
    elif target == "BINARY":
        target = str(tmp_path / "bin.toml")
        Path(target).write_bytes(b"\xff\xfe\x00garbage")
    kind, text = check(Path(target))
    assert kind == "error" and target in text, text


def test_third_party_parameters_must_be_finite(tmp_path):
    from cosim.errors import ScenarioError
    from cosim.scenario.loader import load_scenario

    doc = tomllib.loads((ROOT / "tests" / "scenarios" / "thirdparty_quarter_car.toml").read_text())
    doc["vehicle"][0]["fmu"] = str(tmp_path / "car.fmu")
    (tmp_path / "car.fmu").write_bytes(b"")
    doc["vehicle"][0]["parameters"] = {"mass": math.nan}
    doc["vehicle"][0].setdefault("ports", {})
    with pytest.raises(ScenarioError, match=r"vehicle\[0\]\.parameters\.mass: expected a finite number"):
        load_scenario(doc, base_dir=tmp_path)
