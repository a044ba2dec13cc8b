"""One FMI 2.0 / 3.0 co-simulation FMU instance: a thin, fast adapter over FMPy.

The model description is read and checked before anything is loaded (names through
`cosim.model_description`); what differs between FMI 2 and 3 is in `cosim.fmi_adapters`. Hot-path
calls (get/set of coupled reals, doStep, state save/restore) go straight to the raw ctypes functions
with value-reference and value arrays built once (in-process: to the slave's array protocol or its
list contract, `cosim.pythonfmu_runtime`); every call is counted and timed in `stats`, with the
tally inlined (two clock reads a call: the master-overhead figure needs the FMU side of each).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import time
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from time import perf_counter
from typing import Any
from xml.etree import ElementTree

import numpy as np

from cosim import fmu_archive, pythonfmu_exit
from cosim.errors import FmuError
from cosim.fmi_adapters import FmiAdapter, LogSink, adapter_class
from cosim.model_description import PARAMETER_CAUSALITIES, REAL_TYPES, ModelDescriptionView
from cosim.pythonfmu_runtime import InProcessAdapter, is_pythonfmu
from cosim.statistics import CallStats

LOG_LINES = 20

# Input timing (docs/interface.md, "Step semantics"): what the inputs set before doStep(t, h) mean.
END_OF_STEP = "end_of_step"  # values at t + h (our FMUs; declared by a vendor annotation)
HOLD = "hold"  # held constant over the step (FMI standard, canInterpolateInputs=false)
INTERPOLATE = "interpolate"  # value at t plus a first derivative (FMI 2, canInterpolateInputs=true)
INPUT_TIMINGS = (END_OF_STEP, HOLD, INTERPOLATE)
ANNOTATION_TOOL = "vbi-cosim"  # <VendorAnnotations><Tool name=...> (FMI 2), <Annotation type=...> (FMI 3)

# FMI runtimes: how an FMU's calls are made (FmuInstance.load)
AUTO = "auto"  # pythonfmu FMUs in-process (their binary would call the same Python methods), others by binary
BINARY = "binary"  # every FMU through its own binary, loaded by FMPy
RUNTIMES = (AUTO, BINARY)
RUNTIME_VARIABLE = "COSIM_FMI_RUNTIME"  # the default for this process and the processes it starts


def fmi_runtime() -> str:
    """The runtime FMUs load with unless told otherwise: $COSIM_FMI_RUNTIME, else "auto"."""
    return os.environ.get(RUNTIME_VARIABLE) or AUTO


def check_runtime(runtime: str) -> str:
    if runtime not in RUNTIMES:
        raise FmuError(f"unknown FMI runtime {runtime!r} (one of {', '.join(RUNTIMES)}; ${RUNTIME_VARIABLE})")
    return runtime


_EXTRACTED: dict[tuple[str, int], str] = {}
_ANNOTATED: dict[tuple[str, int], str | None] = {}


def extracted_dir(path: Path) -> str:
    """Unzip `path` once per (file, mtime): all instances of one FMU share one extraction."""
    resolved = Path(path).resolve()
    key = (str(resolved), resolved.stat().st_mtime_ns)
    if key not in _EXTRACTED:
        _EXTRACTED[key] = fmu_archive.extract(resolved)  # member names vetted, damage reported
        pythonfmu_exit.watch(_EXTRACTED[key])  # pythonfmu's exit-time double free
    return _EXTRACTED[key]


@atexit.register
def _remove_extractions() -> None:
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)


def _describe(path: Path, name: str) -> ModelDescriptionView:
    """Read and vet the model description: FMI 2/3 co-simulation only."""
    if not Path(path).is_file():
        raise FmuError(f"instance {name!r}: FMU file not found: {path}")
    version = _fmi_version(path)
    if version is not None and version != "2.0" and not version.startswith("3."):
        raise FmuError(f"instance {name!r}: FMI {version} is not supported (FMI 2.0 and 3.0 only): {path}")
    view = ModelDescriptionView.read(path, f"instance {name!r}", FmuError)
    md = view.model_description
    if md.fmiVersion not in ("2.0", "3.0") and not md.fmiVersion.startswith("3."):
        raise FmuError(
            f"instance {name!r}: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 only): {path}"
        )
    if md.coSimulation is None:
        raise FmuError(
            f"instance {name!r}: {Path(path).name} is a model-exchange-only FMU; "
            "the master needs a co-simulation FMU"
        )
    return view


def declared_input_timing(path: Path) -> str | None:
    """The input timing our vendor annotation declares in the archive's model description, if any.

    FMI 2: `<VendorAnnotations><Tool name="vbi-cosim"><InputTiming value="end_of_step"/></Tool>`;
    FMI 3: `<Annotations><Annotation type="vbi-cosim"><InputTiming value="end_of_step"/></Annotation>`.
    """
    resolved = Path(path).resolve()
    key = (str(resolved), resolved.stat().st_mtime_ns)
    if key not in _ANNOTATED:
        value = None
        try:
            with zipfile.ZipFile(resolved) as archive:
                root = ElementTree.fromstring(archive.read("modelDescription.xml"))
            tools = [t for t in root.findall("VendorAnnotations/Tool") if t.get("name") == ANNOTATION_TOOL]
            tools += [a for a in root.findall("Annotations/Annotation") if a.get("type") == ANNOTATION_TOOL]
            for tool in tools:
                timing = tool.find("InputTiming")
                if timing is not None:
                    value = timing.get("value")
        except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError):
            value = None
        _ANNOTATED[key] = value
    return _ANNOTATED[key]


def input_timing(path: Path, md: Any) -> str:
    """How the master must give this FMU its inputs: our annotation, else the FMI standard."""
    declared = declared_input_timing(path)
    if declared is not None:
        if declared not in INPUT_TIMINGS:
            raise FmuError(
                f"{Path(path).name}: unknown input timing {declared!r} in its {ANNOTATION_TOOL} "
                f"annotation (one of {', '.join(INPUT_TIMINGS)})"
            )
        return declared
    if adapter_class(md.fmiVersion != "2.0").input_derivatives and md.coSimulation.canInterpolateInputs:
        return INTERPOLATE
    return HOLD  # FMI 2 without canInterpolateInputs, and FMI 3 (no input derivatives in co-simulation)


def _fmi_version(path: Path) -> str | None:
    """The fmiVersion attribute of the archive's model description (None if unreadable)."""
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            for _, element in ElementTree.iterparse(xml, events=("start",)):
                return element.get("fmiVersion")
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError):
        return None
    return None


class FmuInstance:
    """A loaded, instantiated co-simulation FMU with counted and timed calls."""

    def __init__(self, name: str, path: Path, view: ModelDescriptionView, adapter: FmiAdapter, log: LogSink):
        self.name = name
        # end_of_step / hold / interpolate (see INPUT_TIMINGS); may be overridden before the master is built
        self.input_timing = input_timing(path, view.model_description)
        self.path = Path(path)
        self.view = view
        self.model_description = view.model_description
        self.fmi_version = adapter.version
        self.runtime = adapter.runtime  # "binary" or "in-process"
        self.adapter = adapter
        self.stats = CallStats(adapter.runtime)
        self._step_count = self.stats.counter("do_step")  # the hot paths tally on their counters
        self._get_state_count = self.stats.counter("get_state")
        self._set_state_count = self.stats.counter("set_state")
        self.log = log  # the FMU's recent log lines (filled by its logger callback)
        self._slave = adapter.slave
        self._component = adapter.component
        self._state: Any = None
        self._terminated = False
        self._worst_status = 0  # after fmi2Error only freeInstance is allowed, after fmi2Fatal nothing
        self._raw_do_step = adapter.raw_do_step
        self._step_args = adapter.step_args
        if self._step_args:  # the plain do_step has no out-arguments to pass and read
            self.do_step = self._do_step_reporting  # type: ignore[method-assign]
        self._raw_get_state, self._raw_set_state = adapter.get_state, adapter.set_state
        self._raw_free_state = adapter.free_state
        self._new_state = adapter.new_state
        self._state_ref = adapter.state_ref
        self._frees_states = adapter.frees_states
        if adapter.overwrites_states:  # the state object of the last save is reused
            self.save_state = self._save_state_over  # type: ignore[method-assign]

    # ---------------------------------------------------------------- loading

    @classmethod
    def load(
        cls,
        path: str | Path,
        name: str,
        parameters: Mapping[str, Any] | None = None,
        runtime: str | None = None,
    ) -> FmuInstance:
        """Check the model description, instantiate the FMU and set `parameters` by name.

        `runtime` (default `fmi_runtime()`): "auto" runs pythonfmu FMUs in-process
        (cosim.pythonfmu_runtime) and every other FMU through its binary; "binary" loads all
        through their binaries with FMPy.
        """
        path = Path(path)
        view = _describe(path, name)
        for pname in parameters or {}:
            _parameter_variable(view, pname, name)
        unzip = extracted_dir(path)
        log = LogSink(maxlen=LOG_LINES)
        log.instance = name
        adapter_type: type[FmiAdapter] = adapter_class(view.fmi3)
        if check_runtime(runtime or fmi_runtime()) == AUTO and is_pythonfmu(unzip, view.model_description):
            adapter_type = InProcessAdapter
        try:
            slave = adapter_type.instantiate(view.model_description, unzip, name, log)
        except Exception as exc:
            raise FmuError(
                f"instance {name!r}: cannot instantiate {path.name}: {exc}{_log_tail(log)}"
            ) from exc
        inst = cls(name, path, view, adapter_type(slave), log)
        try:
            inst.set_parameters(parameters or {})
        except FmuError:
            inst.terminate()
            raise
        return inst

    @property
    def can_iterate(self) -> bool:
        """True when the FMU declares canGetAndSetFMUstate (needed for rollback)."""
        return self.view.can_iterate

    @property
    def unzip_directory(self) -> str:
        """Where the FMU archive was extracted (shared by all instances of one file)."""
        return self._slave.unzipDirectory

    @property
    def model_identifier(self) -> str:
        return self.model_description.coSimulation.modelIdentifier

    def variable(self, name: str) -> Any:
        """The model-description variable `name` (for "x[i]" of an FMI 3 array: the array)."""
        var, _ = self.resolve(name)
        return var

    def resolve(self, name: str) -> tuple[Any, int | None]:
        """(variable, element index or None): FMI 2 scalar "x[i]" or element i of FMI 3 array "x"."""
        found = self.view.lookup(name)
        if found is not None:
            return found
        array = self.view.array_of(name)
        if array is not None:
            raise FmuError(f"instance {self.name!r}: {name!r} is outside array {array.name!r}")
        raise FmuError(f"instance {self.name!r} ({self.path.name}) has no variable {name!r}")

    def group(self, names: Sequence[str]) -> VariableGroup:
        """A VariableGroup over the real variables `names` (resolved once)."""
        return VariableGroup(self, names)

    def set_parameters(self, parameters: Mapping[str, Any]) -> None:
        """Set parameters by name, converted to the types the model description declares."""
        for pname, value in parameters.items():
            var = _parameter_variable(self.view, pname, self.name)
            self._set_typed(var, value)

    def _set_typed(self, var: Any, value: Any) -> None:
        vr = [var.valueReference]
        kind = var.type
        try:
            if var.dimensions:
                values = list(np.ravel(value))
                size = self.view.array_size(var)
                if len(values) != size:
                    raise FmuError(f"instance {self.name!r}: parameter {var.name!r} needs {size} values")
            else:
                values = [value]
            if kind in ("Real", "Float64", "Float32"):
                values = [float(v) for v in values]
            elif kind in ("Integer", "Enumeration") or kind.startswith(("Int", "UInt")):
                if any(isinstance(v, bool) or float(v) != int(v) for v in values):
                    raise FmuError(
                        f"instance {self.name!r}: parameter {var.name!r} needs an integer, got {value!r}"
                    )
                values = [int(v) for v in values]
            elif kind == "Boolean":
                values = [bool(v) for v in values]
            elif kind == "String":
                values = [str(v) for v in values]
            else:
                raise FmuError(f"instance {self.name!r}: parameter {var.name!r} has unsupported type {kind}")
        except (TypeError, ValueError) as exc:
            raise FmuError(
                f"instance {self.name!r}: bad value {value!r} for parameter {var.name!r}: {exc}"
            ) from exc
        self._call("setup", f"set {var.name}", self.adapter.setter(kind), vr, values)

    # ---------------------------------------------------------------- life cycle

    def enter_initialization(self, start_time: float, stop_time: float | None = None) -> None:
        """setupExperiment (FMI 2) and enterInitializationMode."""
        for call, function, kwargs in self.adapter.initialization_calls(start_time, stop_time):
            self._call("setup", call, function, time_=start_time, **kwargs)

    def exit_initialization(self, start_time: float = 0.0) -> None:
        self._call("setup", "exitInitializationMode", self._slave.exitInitializationMode, time_=start_time)

    def do_step(self, t: float, h: float, rollback: bool) -> None:
        """doStep(t, h); `rollback` = the master may restore an earlier state afterwards."""
        start = perf_counter()
        status = self._raw_do_step(self._component, t, h, 0 if rollback else 1)
        seconds = perf_counter() - start
        count = self._step_count  # CallStats.tally, inlined (VariableGroup._fetch)
        count.calls += 1
        count.seconds += seconds
        self.stats.total_seconds += seconds
        if status > 1:
            self._step_failed(status, t, h)

    def _do_step_reporting(self, t: float, h: float, rollback: bool) -> None:
        """do_step of an FMU whose doStep also reports (FMI 3: early return, termination)."""
        start = perf_counter()
        status = self._raw_do_step(self._component, t, h, 0 if rollback else 1, *self._step_args)
        self.stats.add("do_step", perf_counter() - start)
        if status > 1:
            self._step_failed(status, t, h)
        stopped = self.adapter.incomplete_step()
        if stopped is not None:
            raise FmuError(
                f"instance {self.name!r}: doStep from t={t:.9g} s requested termination or returned "
                f"early (at t={stopped:.9g} s); the master needs complete steps"
            )

    def _step_failed(self, status: int, t: float, h: float) -> None:
        self._fail(status, f"doStep from t={t:.9g} s with step {h:.6g} s")

    def save_state(self) -> None:
        """Save the current state, freeing the previous snapshot first (one handle per instance)."""
        if self._state is not None and self._frees_states:
            self._free_state()
        state = self._new_state()
        ref = self._state_ref(state)
        start = perf_counter()
        status = self._raw_get_state(self._component, ref)
        self.stats.tally(self._get_state_count, perf_counter() - start)
        if status > 1:
            self._check(status, "getFMUstate")
        self._state = state

    def _save_state_over(self) -> None:
        """save_state of an adapter that overwrites a saved state (`FmiAdapter.overwrites_states`,
        what fmi2GetFMUstate does with an existing state): the one snapshot is replaced in place,
        nothing is allocated or freed. A failed call leaves the previous snapshot."""
        state = self._state
        if state is None:
            state = self._new_state()
        start = perf_counter()
        status = self._raw_get_state(self._component, state)
        seconds = perf_counter() - start
        count = self._get_state_count  # CallStats.tally, inlined
        count.calls += 1
        count.seconds += seconds
        self.stats.total_seconds += seconds
        if status > 1:
            self._check(status, "getFMUstate")
        self._state = state

    def restore_state(self) -> None:
        """Restore the snapshot of the last save_state (it stays valid for further restores)."""
        start = perf_counter()
        status = self._raw_set_state(self._component, self._state)
        seconds = perf_counter() - start
        count = self._set_state_count  # CallStats.tally, inlined
        count.calls += 1
        count.seconds += seconds
        self.stats.total_seconds += seconds
        if status > 1:
            self._check(status, "setFMUstate")

    def _free_state(self) -> None:
        ref = self._state_ref(self._state)
        start = perf_counter()
        status = self._raw_free_state(self._component, ref)
        self.stats.add("free_state", perf_counter() - start)
        self._state = None
        if status > 1:
            self._check(status, "freeFMUstate")

    def serialize_state(self) -> bytes:
        """The snapshot of the last save_state, serialised by the FMU (canSerializeFMUstate)."""
        return self._call("get_state", "serializeFMUstate", self.adapter.serialize, self._state)

    def restore_serialized(self, blob: bytes) -> None:
        """Deserialise `blob` into a new state, set it and free it (the saved snapshot stays)."""
        state = self._call("set_state", "deSerializeFMUstate", self.adapter.deserialize, blob)
        try:
            self._check(self._raw_set_state(self._component, state), "setFMUstate")
        finally:
            self._raw_free_state(self._component, self._state_ref(state))

    def real_outputs(self) -> list[str]:
        """Names of every Real/Float64 output (FMI 3 arrays by their array name)."""
        return self.view.real_outputs()

    def continuous_inputs(self, names: Sequence[str]) -> np.ndarray:
        """Per name: True for a continuous input (the variables input timing applies to)."""
        flags = []
        for name in names:
            var, _ = self.resolve(name)
            flags.append(var.causality == "input" and (var.variability or "continuous") == "continuous")
        return np.asarray(flags, dtype=bool)

    def derivatives(self, names: Sequence[str]) -> InputDerivatives:
        """First derivatives of the FMI 2 inputs `names`, set with fmi2SetRealInputDerivatives."""
        return InputDerivatives(self, names)

    def terminate(self) -> None:
        """Free the saved state, terminate and free the instance (idempotent).

        FMI forbids every call after fmi2Fatal and all but freeInstance after fmi2Error; such an
        instance is left alone (its memory is lost, which beats crashing the process).
        """
        if self._terminated:
            return
        self._terminated = True
        if self._worst_status >= 4:
            return
        try:
            if self._worst_status < 3:
                if self._state is not None:
                    self._free_state()
                self._slave.terminate()
        except Exception:
            pass  # an FMU that already failed may refuse to terminate; freeing still matters
        finally:
            try:
                self._slave.freeInstance()
            except Exception:
                pass

    # ---------------------------------------------------------------- internals

    def _status(self, status: int) -> str:
        return self.adapter.status(status)

    def _check(self, status: int, call: str) -> None:
        if status > 1:
            self._fail(status, call)

    def _fail(self, status: int, call: str) -> None:
        """Record a failed FMI call (status > fmiWarning) and raise, with the FMU's last log lines."""
        self._worst_status = max(self._worst_status, status)
        raise FmuError(f"instance {self.name!r}: {call} returned {self._status(status)}{_log_tail(self.log)}")

    def _call(self, kind: str, call: str, function, *args, time_: float | None = None, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        except FmuError:
            raise
        except Exception as exc:
            at = "" if time_ is None else f" at t={time_:.9g} s"
            raise FmuError(f"instance {self.name!r}: {call}{at} failed: {exc}{_log_tail(self.log)}") from exc
        finally:
            self.stats.add(kind, time.perf_counter() - start)

    def __repr__(self) -> str:
        return f"FmuInstance({self.name!r}, {self.path.name}, FMI {self.fmi_version})"


class VariableGroup:
    """Real variables of one instance read or written together in one raw FMI call.

    Value references and the ctypes value buffer are built once, and so are the adapter's calls
    for them (`FmiAdapter.real_transfers`); get/set exchange numpy arrays through a numpy view of
    that buffer (no per-variable Python work). Elements of FMI 3 arrays
    are addressed as "x[i]"; the whole array is transferred, and a set of only some elements
    reads the array first so the others keep their values.
    """

    def __init__(self, instance: FmuInstance, names: Sequence[str]):
        self.instance = instance
        self.names = tuple(names)
        if len(set(self.names)) != len(self.names):
            raise FmuError(
                f"instance {instance.name!r}: a variable group lists a variable twice: {self.names}"
            )
        vrs: list[int] = []
        offsets: dict[int, int] = {}
        total = 0
        positions = []
        for name in self.names:
            var, element = instance.resolve(name)
            if var.type not in REAL_TYPES:
                raise FmuError(
                    f"instance {instance.name!r}: variable {name!r} is {var.type}; coupled variables must be Real/Float64"
                )
            if var.valueReference not in offsets:
                offsets[var.valueReference] = total
                vrs.append(var.valueReference)
                total += instance.view.size(var)
            positions.append(offsets[var.valueReference] + (element or 0))
        self.size = len(self.names)
        self._n_vr = len(vrs)
        self._n_values = total
        self._vr = (ctypes.c_uint * self._n_vr)(*vrs)
        self._buffer = (ctypes.c_double * max(total, 1))()
        self._view = np.ctypeslib.as_array(self._buffer)[:total]
        index = np.asarray(positions, dtype=np.intp)
        self._identity = total == len(index) and np.array_equal(index, np.arange(total))
        self._index = index
        self._partial = len(set(positions)) < total
        self._stats = instance.stats
        self._get_count, self._set_count = self._stats.counter("get"), self._stats.counter("set")
        # the adapter's calls for this group, laid out once: the raw FMI functions with the ctypes
        # arrays, or in-process the slave's array protocol or its list contract
        self._get, self._get_args, self._set, self._set_args = instance.adapter.real_transfers(
            self._vr, self._n_vr, self._buffer, total
        )
        self.view = self._view if self._identity else None  # identity groups: write inputs here, then flush()

    def get(self) -> np.ndarray:
        """Current values, in the order of `names` (a new array)."""
        self._fetch()
        return self._view.copy() if self._identity else self._view[self._index]

    def read_into(self, out: np.ndarray) -> None:
        """Current values, in the order of `names`, written into `out` (no new array)."""
        self._fetch()
        if self._identity:
            out[:] = self._view
        else:
            np.take(self._view, self._index, out=out)

    def set(self, values: np.ndarray) -> None:
        """Write `values` (in the order of `names`)."""
        if self._identity:
            self._view[:] = values
        else:
            if self._partial:
                self._fetch()
            self._view[self._index] = values
        self.flush()

    def flush(self) -> None:
        """Write the values placed in `view` (identity groups only): set() without the copy."""
        start = perf_counter()
        status = self._set(*self._set_args)
        seconds = perf_counter() - start
        count = self._set_count  # CallStats.tally, inlined (see _fetch)
        count.calls += 1
        count.seconds += seconds
        self._stats.total_seconds += seconds
        if status > 1:
            self.instance._fail(status, f"set of {', '.join(self.names)}")

    def _fetch(self) -> None:
        """The FMU's current values into the group's buffer."""
        start = perf_counter()
        status = self._get(*self._get_args)
        seconds = perf_counter() - start
        count = self._get_count  # CallStats.tally without its call: counted and timed, as documented there
        count.calls += 1
        count.seconds += seconds
        self._stats.total_seconds += seconds
        if status > 1:
            self.instance._fail(status, f"get of {', '.join(self.names)}")

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"VariableGroup({self.instance.name!r}, {list(self.names)})"


class InputDerivatives:
    """First-order input derivatives of FMI 2 inputs (canInterpolateInputs), one raw call per set."""

    def __init__(self, instance: FmuInstance, names: Sequence[str]):
        if not instance.adapter.input_derivatives:
            raise FmuError(f"instance {instance.name!r}: input derivatives exist only in FMI 2 co-simulation")
        self.instance = instance
        self.names = tuple(names)
        vrs = [instance.resolve(name)[0].valueReference for name in self.names]
        n = len(vrs)
        self._vr = (ctypes.c_uint * n)(*vrs)
        self._order = (ctypes.c_int * n)(*([1] * n))
        self._buffer = (ctypes.c_double * max(n, 1))()
        self.view = np.ctypeslib.as_array(self._buffer)[:n]
        self._function = instance.adapter.input_derivative_function()
        self._args = (instance._component, self._vr, n, self._order, self._buffer)

    def set(self, values: np.ndarray) -> None:
        """Set d/dt of each input (in the order of `names`) for the next doStep."""
        self.view[:] = values
        inst = self.instance
        start = perf_counter()
        status = self._function(*self._args)
        inst.stats.add("set", perf_counter() - start)
        if status > 1:
            inst._fail(status, f"fmi2SetRealInputDerivatives of {', '.join(self.names)}")


def _parameter_variable(view: ModelDescriptionView, pname: str, instance: str) -> Any:
    var = view.variables.get(pname)
    if var is None:
        raise FmuError(f"instance {instance!r}: unknown parameter {pname!r}")
    if var.causality not in PARAMETER_CAUSALITIES:
        raise FmuError(f"instance {instance!r}: {pname!r} is not a parameter (causality {var.causality})")
    return var


def _log_tail(log: Iterable[str]) -> str:
    lines = [line for line in log if line.strip()]
    if not lines:
        return ""
    return "\n  FMU log:\n    " + "\n    ".join(lines[-5:])
