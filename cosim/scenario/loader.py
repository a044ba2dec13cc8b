"""Read a scenario (TOML file or dict), merge its `[[case]]` variants, validate into `Scenario`s.

Every problem becomes one `ScenarioError` whose message names the file, the dotted key and what
is expected (reading and messages shared with the sweep format: `cosim.documents`). The file is
read before the schema (pydantic, the FMU cores' limits) is imported: an unreadable file costs
nothing more.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.document_files import cap, check_depth, read_toml
from cosim.errors import ScenarioError

if TYPE_CHECKING:
    from cosim.documents import ErrorFormat
    from cosim.scenario.schema import Case, Scenario

DISCRIMINATOR_TAGS = (
    "builtin",
    "file",
    "modal",
    "multibody",
)  # third members: bridge modal, vehicle multibody
MAX_TABLE_BYTES = 50_000_000  # mesh, irregularity and ballast CSV files


@dataclass(frozen=True)
class ScenarioCase:
    """One runnable variant: the validated scenario and the merged document it came from."""

    name: str | None  # None when the scenario defines no [[case]]
    label: str
    scenario: Scenario
    document: dict[str, Any] = field(repr=False)


@dataclass(frozen=True)
class ScenarioDocument:
    """A loaded scenario file: where it came from and its cases (one if it defines none).

    (`duplicates` pairs it with `cosim.sweep.spec.SweepPlan`: the same shape of fields, another record.)
    """

    source: str
    base_dir: Path
    title: str
    cases: tuple[ScenarioCase, ...]

    @property
    def has_cases(self) -> bool:
        return self.cases[0].name is not None

    def case(self, name: str) -> ScenarioCase:
        for c in self.cases:
            if c.name == name:
                return c
        raise ScenarioError(
            f"{self.source}: no case named {name!r}; cases: {', '.join(str(c.name) for c in self.cases)}"
        )


def load_scenario(
    source: str | Path | dict, base_dir: str | Path | None = None, overrides: list[str] | None = None
) -> ScenarioDocument:
    """Load and validate a scenario file (or an already-parsed dict, or an SSP system) into its cases.

    `overrides` are `KEY=VALUE` assignments (`cosim run --set`) applied to the document before
    it is validated (`cosim.scenario.overrides`).
    """
    if isinstance(source, dict):
        check_depth(source, "<scenario dict>")
        raw, label = copy.deepcopy(source), "<scenario dict>"
        base = Path(base_dir) if base_dir else Path.cwd()
    elif Path(source).suffix.lower() in (".ssp", ".ssd"):
        from cosim.ssp import scenario_from_ssp

        label = str(source)
        raw, ssp_folder = scenario_from_ssp(source)
        base = Path(base_dir) if base_dir else ssp_folder
    else:
        path = Path(source)
        label = str(path)
        raw = read_toml(path, label, "scenario file")
        base = Path(base_dir) if base_dir else path.resolve().parent
    check_depth(raw, label)
    base = base.resolve()
    if overrides:
        from cosim.scenario.overrides import apply_overrides

        raw = apply_overrides(raw, list(overrides), label)
    title: str = raw["title"] if isinstance(raw.get("title"), str) else ""
    if not title and not isinstance(source, dict):
        title = Path(source).stem

    if "sweep" in raw and not isinstance(source, dict):
        raise ScenarioError(
            f"{label}: this is a sweep document (it has a [sweep] table); run it with `cosim sweep {label}`"
        )
    from pydantic import ValidationError

    from cosim.scenario.schema import Case

    raw_cases = raw.pop("case", None)
    if raw_cases is None:
        scenario = _validate(raw, base, label)
        return ScenarioDocument(label, base, title, (ScenarioCase(None, title, scenario, raw),))
    if not isinstance(raw_cases, list) or not raw_cases:
        raise ScenarioError(f"{label}: case: expected an array of tables ([[case]]) with at least one entry")
    cases = []
    seen: set[str] = set()
    for j, entry in enumerate(raw_cases):
        try:
            case = Case.model_validate(entry)
        except ValidationError as exc:
            raise ScenarioError(_errors().message(exc, label, prefix=f"case[{j}].", model=Case)) from None
        if case.name in seen:
            raise ScenarioError(f"{label}: case[{j}].name: {case.name!r} is used by another case")
        seen.add(case.name)
        merged = _merge_case(raw, case, label, j)
        scenario = _validate(merged, base, label, case=f"case[{j}] ({case.name})")
        cases.append(ScenarioCase(case.name, case.label or case.name, scenario, merged))
    return ScenarioDocument(label, base, title, tuple(cases))


def _merge_case(base: dict, case: Case, label: str, j: int) -> dict:
    merged = copy.deepcopy(base)
    for key, value in case.overrides().items():
        if key != "vehicle":
            merged[key] = _deep_merge(merged.get(key), value)
            continue
        vehicles = merged.get("vehicle")
        if not isinstance(vehicles, list):
            raise ScenarioError(
                f"{label}: case[{j}].vehicle: the base scenario has no [[vehicle]] to override"
            )
        if isinstance(value, dict):
            merged["vehicle"] = [_deep_merge(v, value) for v in vehicles]
        elif len(value) != len(vehicles):
            raise ScenarioError(
                f"{label}: case[{j}].vehicle: expected {len(vehicles)} [[case.vehicle]] "
                f"entries (one per base vehicle), got {len(value)}"
            )
        else:
            merged["vehicle"] = [_deep_merge(v, w) for v, w in zip(vehicles, value)]
    return merged


def _deep_merge(base: Any, override: Any) -> Any:
    """Tables merge key by key; anything else replaces."""
    if isinstance(base, dict) and isinstance(override, dict):
        out = dict(base)
        for key, value in override.items():
            out[key] = _deep_merge(base.get(key), value)
        return out
    return copy.deepcopy(override)


def _validate(raw: dict, base: Path, label: str, case: str | None = None) -> Scenario:
    from pydantic import ValidationError

    from cosim.scenario.schema import Scenario

    doc = _resolve_paths(copy.deepcopy(raw), base)
    where = f"{label}: {case}:" if case else f"{label}:"
    try:
        scenario = Scenario.model_validate(doc)
    except ValidationError as exc:
        raise ScenarioError(_errors().message(exc, where.rstrip(":"))) from None
    except (ArithmeticError, ValueError) as exc:  # a safety net: the schema's checks should name the key
        raise ScenarioError(
            f"{where} the numbers cannot be evaluated ({exc}); check the magnitudes of "
            f"[simulation], [bridge] and [[vehicle]]"
        ) from None
    _check_files(scenario, where)
    _check_tables(scenario, where)
    return scenario


def _resolve_paths(doc: dict, base: Path) -> dict:
    """Make every file path in the document absolute, relative to the scenario's folder."""
    from cosim.scenario.schema import BUILTIN_BRIDGE, BUILTIN_MODAL_BRIDGE, BUILTIN_MULTIBODY, BUILTIN_VEHICLE

    def fix(table: Any, key: str, keep: tuple[str, ...] = ()) -> None:
        if isinstance(table, dict) and isinstance(table.get(key), str) and table[key] not in keep:
            table[key] = str((base / table[key]).resolve())

    fix(doc.get("bridge"), "fmu", keep=(BUILTIN_BRIDGE, BUILTIN_MODAL_BRIDGE))
    bridge = doc.get("bridge")
    if isinstance(bridge, dict):
        fix(bridge.get("parameters"), "mesh_file")
        fix(bridge.get("section"), "file")
        fix(bridge.get("parameters"), "modes_file")
    for vehicle in doc.get("vehicle", []) if isinstance(doc.get("vehicle"), list) else []:
        fix(vehicle, "fmu", keep=(BUILTIN_VEHICLE, BUILTIN_MULTIBODY))
        if isinstance(vehicle, dict):
            fix(vehicle.get("description"), "file")
    track = doc.get("track")
    if isinstance(track, dict):
        fix(track.get("irregularity"), "file")
        fix(track.get("ballast"), "file")
    fix(doc.get("output"), "folder")
    return doc


def _check_files(scenario: Scenario, where: str) -> None:
    from cosim.scenario.schema import BuiltinBridge, FileBridge

    b = scenario.bridge
    files: list[tuple[str, str | None]] = []
    if isinstance(b, FileBridge):
        files.append(("bridge.fmu", b.fmu))
    elif isinstance(b, BuiltinBridge):
        files.append(("bridge.parameters.mesh_file", b.parameters.mesh_file))
        if b.section is not None:
            files.append(("bridge.section.file", b.section.file))
    files += [(f"vehicle[{k}].fmu", v.fmu) for k, v in enumerate(scenario.vehicles) if not v.builtin]
    if scenario.track is not None:
        files.append(("track.irregularity.file", scenario.track.irregularity.file))
        files.append(("track.ballast.file", scenario.track.ballast.file))
    for key, name in files:
        if name is not None and not Path(name).is_file():
            raise ScenarioError(f"{where} {key}: file not found: {name}")


def _check_tables(scenario: Scenario, where: str) -> None:
    """Read the mesh, irregularity and ballast tables as the bridge FMU will (same code)."""
    if not scenario.bridge.builtin:
        return
    b = scenario.bridge
    from vbi_fmus.bridge.vbi_bridge.mesh import read_mesh
    from vbi_fmus.bridge.vbi_bridge.track import ballast_compliance, irregularity

    from cosim.scenario.schema import MAX_ELEMENTS, BuiltinBridge

    checks: list[tuple[str, str | None, Callable[[], object]]] = []
    if isinstance(b, BuiltinBridge) and b.parameters.mesh_file is not None:  # the modal bridge has no mesh
        mesh_file, spans = b.parameters.mesh_file, b.parameters.span_length

        def mesh() -> None:
            nodes = read_mesh(mesh_file, spans).nodes
            if len(nodes) - 1 > MAX_ELEMENTS:
                raise ValueError(f"{len(nodes) - 1} elements, at most {MAX_ELEMENTS} are allowed")

        checks.append(("bridge.parameters.mesh_file", mesh_file, mesh))
    track = scenario.track
    if track is not None and track.irregularity.kind == "table":
        checks.append(
            (
                "track.irregularity.file",
                track.irregularity.file,
                lambda: irregularity("table", file=track.irregularity.file),
            )
        )
    if track is not None and track.ballast.kind == "table":
        checks.append(
            (
                "track.ballast.file",
                track.ballast.file,
                lambda: ballast_compliance("table", file=track.ballast.file),
            )
        )
    for key, name, check in checks:
        assert name is not None  # a mesh file, or the file of kind = "table" (the schema requires it)
        try:
            if Path(name).stat().st_size > MAX_TABLE_BYTES:
                raise ValueError(f"larger than {MAX_TABLE_BYTES // 1_000_000} MB")
            check()
        except (ValueError, OSError) as exc:  # UnicodeDecodeError is a ValueError
            text = str(exc)
            for name_prefix in ("mesh_file: ", "irregularity_file: ", "ballast_file: "):
                text = text.removeprefix(name_prefix)
            raise ScenarioError(f"{where} {key}: {cap(text)}") from None


# ---------------------------------------------------------------------------------------------
# error messages


@cache
def _errors() -> ErrorFormat:
    """The scenario's messages (`cosim.documents.ErrorFormat`), made with the first of them."""
    from cosim.documents import ErrorFormat
    from cosim.scenario.schema import Scenario

    class _ScenarioErrors(ErrorFormat):
        """The scenario's union tags stand right after `bridge` and `vehicle[k]` (elsewhere `file` is a key)."""

        def strip(self, loc: tuple) -> tuple:
            out: list = []
            for item in loc:
                if item in self.tags and (out[-1:] == ["bridge"] or (len(out) >= 2 and out[-2] == "vehicle")):
                    continue
                if isinstance(item, str) and item.startswith("function-"):
                    continue
                out.append(item)
            return tuple(out)

    return _ScenarioErrors(Scenario, {tag: k for k, tag in enumerate(DISCRIMINATOR_TAGS)}, root="scenario")
