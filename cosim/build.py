"""Build the project's own FMUs from source with pythonfmu, cached by a hash of the sources.

The build runs in a subprocess so that the builder's imports never enter this interpreter's
`sys.modules` (pythonfmu FMUs share the host's interpreter). Modules that several FMUs bundle
(the shared slave base, a wrapper script another FMU subclasses) go in under names that carry
their content hash, and the imports of them are rewritten to those names (`stage_script`): FMUs
of the same sources share one module in a host, FMUs of different sources each run their own.
The model description is then
completed with the `<InitialUnknowns>` element that pythonfmu leaves out and with our vendor
annotation declaring end-of-step input timing (docs/interface.md, "Step semantics"), and the
bundled Python modules get their bytecode (`add_bytecode`): every process unpacks an FMU into a new
folder, so without it every run would compile the FMU's modules from source again.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import BuildError
from cosim.file_modes import publish


# the repository's fmus/, installed as the package `vbi_fmus` (setup.py)
def _fmu_sources() -> Path:
    spec = importlib.util.find_spec("vbi_fmus")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("the FMU sources (package vbi_fmus) are not installed; reinstall vbi-cosim")
    return Path(next(iter(spec.submodule_search_locations))).resolve()


FMU_SOURCES = _fmu_sources()
# bump when the post-processing of built FMUs changes (part of the cache key)
BUILD_REVISION = "3: InitialUnknowns, vbi-cosim InputTiming annotation, hash-checked bytecode"


@dataclass(frozen=True)
class FmuSource:
    """Where one of our FMUs lives: its slave script and the physics package it bundles."""

    script: Path
    package: Path
    extra: tuple[Path, ...] = ()  # further packages bundled (the modal bridge reuses the FE one's)
    # modules bundled under content-hashed names (`stage_script`), each after those it imports
    shared: tuple[Path, ...] = ()

    @property
    def files(self) -> list[Path]:
        found = [self.script, *self.shared]
        for root in (self.package, *self.extra):
            found += (
                [root]
                if root.is_file()
                else sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
            )
        return found


SLAVE_BASE = FMU_SOURCES / "vbi_slave_base.py"  # the FMI plumbing of every slave script
BRIDGE_SCRIPT = FMU_SOURCES / "bridge" / "vbi_bridge_fmu.py"
VEHICLE_SCRIPT = FMU_SOURCES / "vehicle" / "vbi_vehicle_fmu.py"
SOURCES = {
    "bridge": FmuSource(BRIDGE_SCRIPT, FMU_SOURCES / "bridge" / "vbi_bridge", shared=(SLAVE_BASE,)),
    "vehicle": FmuSource(VEHICLE_SCRIPT, FMU_SOURCES / "vehicle" / "vbi_vehicle", shared=(SLAVE_BASE,)),
    "multibody_vehicle": FmuSource(
        FMU_SOURCES / "multibody_vehicle" / "vbi_multibody_fmu.py",
        FMU_SOURCES / "multibody_vehicle" / "vbi_multibody",
        (FMU_SOURCES / "vehicle" / "vbi_vehicle",),
        (SLAVE_BASE, VEHICLE_SCRIPT),
    ),
    "modal_bridge": FmuSource(
        FMU_SOURCES / "modal_bridge" / "vbi_modal_bridge_fmu.py",
        FMU_SOURCES / "modal_bridge" / "vbi_modal_bridge",
        (FMU_SOURCES / "bridge" / "vbi_bridge",),
        (SLAVE_BASE, BRIDGE_SCRIPT),
    ),
}


def cache_dir() -> Path:
    """Folder of built FMUs (and unpacked SSPs): $COSIM_CACHE, else the platform's user cache folder
    (platformdirs: ~/.cache/vbi-cosim on Linux, ~/Library/Caches/vbi-cosim on macOS,
    %LOCALAPPDATA%\\vbi-cosim\\Cache on Windows)."""
    root = os.environ.get("COSIM_CACHE")
    if root:
        return Path(root)
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("vbi-cosim", appauthor=False))


def source_hash(source: FmuSource) -> str:
    digest = hashlib.sha256(BUILD_REVISION.encode())
    for path in source.files:
        root = source.script.parent if source.script.parent in path.parents else FMU_SOURCES
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _hashed_imports(text: str, names: dict[str, str]) -> tuple[str, set[str]]:
    """`text` with `from NAME import ...` of each key of `names` turned into the hashed name, and
    the keys it imported; the plain `import NAME` form would bind the hashed name, so it is refused."""
    used = set()
    for name, hashed in names.items():
        if re.search(rf"^\s*import\s+{name}\b", text, re.M):
            raise BuildError(f"import {name}: FMU scripts import shared modules as `from {name} import ...`")
        text, n = re.subn(rf"^(\s*)from\s+{name}\s+import\b", rf"\1from {hashed} import", text, flags=re.M)
        if n:
            used.add(name)
    return text, used


def stage_script(source: FmuSource, folder: Path) -> tuple[Path, list[Path]]:
    """Write into `folder` the slave script and the shared modules it bundles, each shared module
    as `<name>_<sha256[:16]>.py` of its text (with its own imports of shared modules already
    rewritten, so the hash covers them) and every import of one rewritten to that name.
    Returns (script, shared module files)."""
    names: dict[str, str] = {}
    files, used = [], set()
    for module in source.shared:
        text, imported = _hashed_imports(module.read_text(encoding="utf-8"), names)
        used |= imported
        hashed = f"{module.stem}_{hashlib.sha256(text.encode()).hexdigest()[:16]}"
        path = folder / f"{hashed}.py"
        path.write_text(text, encoding="utf-8")
        names[module.stem] = hashed
        files.append(path)
    text, imported = _hashed_imports(source.script.read_text(encoding="utf-8"), names)
    missing = set(names) - used - imported
    if missing:  # bundled but never imported: the script must import it (or it must not be listed)
        raise BuildError(f"{source.script.name}: imports none of {sorted(missing)} (FmuSource.shared)")
    script = folder / source.script.name
    script.write_text(text, encoding="utf-8")
    return script, files


def build_fmu(kind: str, dest: Path | None = None, force: bool = False) -> Path:
    """Return the path of our `kind` FMU ("bridge", "vehicle" or "modal_bridge"), building it if its
    sources changed."""
    if kind not in SOURCES:
        raise BuildError(f"unknown FMU kind {kind!r}; expected one of {sorted(SOURCES)}")
    source = SOURCES[kind]
    for path in (source.script, source.package):
        if not path.exists():
            raise BuildError(f"FMU source missing: {path}")
    folder = Path(dest) if dest else cache_dir() / "fmus" / f"{kind}-{source_hash(source)}"
    target = folder / f"{source.script.stem}.fmu"
    if target.exists() and not force:
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim-build-") as tmp:
        staged = Path(tmp) / "staged"
        staged.mkdir()
        script, shared = stage_script(source, staged)
        bundled = [str(p) for p in (source.package, *source.extra, *shared)]
        states = ["--handle-state", "--serialize-state"]  # our own get/set FMU state, pickled
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", tmp, *states, *bundled]
        env = dict(os.environ)  # the build imports the script: bundled packages must be importable
        packages = (source.package, *source.extra)
        paths = list(dict.fromkeys(str(p.parent) for p in packages)) + [env.get("PYTHONPATH", "")]
        env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, env=env)
        built = list(Path(tmp).glob("*.fmu"))
        if proc.returncode != 0 or len(built) != 1:
            raise BuildError(f"building the {kind} FMU failed:\n{proc.stdout}\n{proc.stderr}")
        add_initial_unknowns(built[0])
        declare_input_timing(built[0])
        add_bytecode(built[0])
        # a private partial file in the target folder, then an atomic rename: concurrent builders
        # (sweep workers, parallel test runs) never see or overwrite a half-written FMU
        fd, partial = tempfile.mkstemp(suffix=".fmu.part", dir=folder)
        os.close(fd)
        shutil.copyfile(built[0], partial)
        publish(partial, target)
    return target


def add_bytecode(fmu: Path) -> None:
    """Add `__pycache__/<module>.<tag>.pyc` next to every module under `resources/`, hash-checked.

    An FMU is unpacked into a new folder by every process, with new modification times, so the
    usual timestamp-checked bytecode could never be reused and every run would compile the modules
    again (~0.15 s for the bridge and vehicle). A hash-checked .pyc (PEP 552) is valid while the
    source's hash matches, wherever and whenever the source was unpacked; an interpreter of another
    version ignores it (the tag names the version) and compiles the source as before.
    """
    import py_compile

    tag = sys.implementation.cache_tag
    if tag is None:  # an interpreter without bytecode caching
        return
    with zipfile.ZipFile(fmu) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()}
    modules = [n for n in entries if n.startswith("resources/") and n.endswith(".py")]
    with tempfile.TemporaryDirectory(prefix="cosim-bytecode-") as tmp:
        for name in modules:
            source = Path(tmp) / name
            source.parent.mkdir(parents=True, exist_ok=True)
            source.write_bytes(entries[name])
            folder, stem = name.rsplit("/", 1)
            member = f"{folder}/__pycache__/{stem[:-3]}.{tag}.pyc"
            compiled = Path(tmp) / member
            try:
                py_compile.compile(
                    str(source),
                    cfile=str(compiled),
                    dfile=name,
                    doraise=True,
                    invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH,
                )
            except py_compile.PyCompileError as exc:
                raise BuildError(f"{fmu.name}: {name} does not compile: {exc.msg}") from None
            entries[member] = compiled.read_bytes()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data in entries.items():
            zout.writestr(name, data)


def add_initial_unknowns(fmu: Path) -> None:
    """Insert `<InitialUnknowns>` listing every output (FMI 2.0 §2.2.8), which pythonfmu omits."""
    with zipfile.ZipFile(fmu) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    structure = root.find("ModelStructure")
    if structure is None or structure.find("InitialUnknowns") is not None:
        return
    outputs = structure.find("Outputs")
    if outputs is None or len(outputs) == 0:
        return
    initial = ET.Element("InitialUnknowns")
    for unknown in outputs:
        ET.SubElement(initial, "Unknown", index=unknown.get("index", ""))
    children = list(structure)
    structure.insert(children.index(outputs) + 1, initial)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data in entries.items():
            zout.writestr(name, data)


def declare_input_timing(fmu: Path, timing: str = "end_of_step") -> None:
    """Declare the FMU's input timing in its model description (a vbi-cosim vendor annotation).

    FMI 2: `<VendorAnnotations><Tool name="vbi-cosim"><InputTiming value=.../></Tool>` before
    `<ModelVariables>`; FMI 3: `<Annotations><Annotation type="vbi-cosim">...` at the end. Without it
    the master follows the FMI standard (inputs held over the step).
    """
    from cosim.fmu import ANNOTATION_TOOL, INPUT_TIMINGS

    if timing not in INPUT_TIMINGS:
        raise BuildError(f"unknown input timing {timing!r}; expected one of {INPUT_TIMINGS}")
    with zipfile.ZipFile(fmu) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    fmi2 = root.get("fmiVersion") == "2.0"
    container_tag, item_tag, key = (
        ("VendorAnnotations", "Tool", "name") if fmi2 else ("Annotations", "Annotation", "type")
    )
    container = root.find(container_tag)
    if container is None:
        container = ET.Element(container_tag)
        if fmi2:  # FMI 2.0 schema order: ... DefaultExperiment, VendorAnnotations, ModelVariables
            variables = root.find("ModelVariables")
            root.insert(list(root).index(variables) if variables is not None else len(root), container)
        else:
            root.append(container)
    for item in container.findall(item_tag):
        if item.get(key) == ANNOTATION_TOOL:
            container.remove(item)
    tool = ET.SubElement(container, item_tag, {key: ANNOTATION_TOOL})
    ET.SubElement(tool, "InputTiming", value=timing)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data in entries.items():
            zout.writestr(name, data)
