"""pythonfmu FMUs run in-process: the FMI calls of pythonfmu's C wrapper, made from Python.

A pythonfmu FMU carries no model code of its own in its binary: `libpythonfmu-export` imports the
script named in `resources/slavemodule.txt` into the host's interpreter and forwards every FMI
call to a method of the slave object (`fmi2GetReal` → `get_real(list of value references)`,
`fmi2DoStep` → `do_step(t, h)`, `fmi2GetFMUstate` → `_get_fmu_state()`, …). Loaded through FMPy,
each call also crosses ctypes and the C++ wrapper (list building, the log queue), several µs a
call against physics of a few µs. `InProcessAdapter` makes the same method calls directly and
keeps the wrapper's semantics (pythonfmu 0.7, docs/interface.md "FMI runtimes"):

- the slave class is the one the wrapper picks: of the classes in the script's namespace that
  have `Fmi2Slave` in their MRO, the one that has it deepest (pythonfmu's builder refuses a
  script where two classes tie; the first such is taken);
- it is instantiated with `instance_name`, `resources` (the folder path), `visible`, `logger`;
  the resources folder goes first on `sys.path`, as the wrapper puts it there;
- statuses: a Python exception is fmi2Fatal (its repr logged as the wrapper logs it), `do_step`
  returning false is fmi2Discard, everything else fmi2OK; the slave's log queue is forwarded to
  the instance's log after every call and emptied;
- FMU states are the objects `_get_fmu_state` returns, each save putting its snapshot in the
  instance's one holder (as fmi2GetFMUstate overwrites an existing state); serialisation is the
  class's `_fmu_state_to_bytes` / `_fmu_state_from_bytes`.

getReal/setReal follow pythonfmu's list contract, unless the slave offers the array protocol
(`cosim_real_arrays`, docs/interface.md "FMI runtimes"): then each variable group moves its values
through a numpy view laid out once, with the same values and side effects.

`cosim run --fmi-runtime binary` (or `COSIM_FMI_RUNTIME=binary`) loads every FMU through its
binary instead; tests check both runtimes give identical bits, statuses and log lines.
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cosim.fmi_adapters import STATUS_NAMES, Fmi2Adapter, LogSink

OK, DISCARD, FATAL = 0, 2, 4
ARRAY_PROTOCOL = "cosim_real_arrays"  # the slave method of the array protocol (InProcessAdapter.real_arrays)
_CLASS_NAME = re.compile(r"<class '[^']+\.([^']+)'")


# the wrapper versions whose semantics this module reproduces (checked by tests/reliability/test_fmi_runtimes.py)
WRAPPER_VERSIONS = re.compile(r"PythonFMU 0\.7(\.\d+)*$", re.IGNORECASE)


def is_pythonfmu(unzip_directory: str | Path, md: Any) -> bool:
    """Whether an extracted FMU is an FMI 2 co-simulation FMU made by a pythonfmu version whose
    wrapper this module reproduces (others, and any other FMU, run through their binary)."""
    resources = Path(unzip_directory) / "resources"
    tool = (getattr(md, "generationTool", None) or "").strip()
    return (
        md.fmiVersion == "2.0"
        and WRAPPER_VERSIONS.match(tool) is not None
        and (resources / "slavemodule.txt").is_file()
    )


def slave_class(module: Any) -> type:
    """The class pythonfmu's wrapper instantiates from a script module (see the module docstring)."""
    chosen, depth = None, 0
    for value in list(vars(module).values()):
        if not isinstance(value, type):
            continue
        for i, base in enumerate(value.__mro__):
            match = _CLASS_NAME.match(repr(base))
            if match is not None and match.group(1) == "Fmi2Slave" and i > depth:
                chosen, depth = value, i
    if chosen is None:
        raise RuntimeError(f"no class deriving from Fmi2Slave in {module.__name__}")
    return chosen


class PythonFmuSlave:
    """One instance of a pythonfmu slave class, called as pythonfmu's C wrapper calls it.

    The typed setters and life-cycle calls raise on statuses worse than fmi2Warning, as FMPy's
    slave methods do; the hot-path functions of `InProcessAdapter` return the status instead.
    """

    def __init__(self, unzip_directory: str, instance_name: str, log: LogSink):
        self.unzipDirectory = unzip_directory
        self.log = log
        resources = str(Path(unzip_directory) / "resources")
        if not sys.path or sys.path[0] != resources:
            sys.path.insert(0, resources)
        module_name = (Path(resources) / "slavemodule.txt").read_text().splitlines()[0].strip()
        module = importlib.import_module(module_name)
        self.cls = slave_class(module)
        self.obj = self.cls(instance_name=instance_name, resources=resources, logger=0, visible=False)
        self.queue = self.obj._get_log_queue()

    def forward_log(self) -> None:
        """Forward the slave's queued log messages to the instance's log, then empty the queue."""
        queue = self.queue
        for message in queue:
            self.log.append(f"[{STATUS_NAMES.get(int(message.status), message.status)}] {message.msg}")
        del queue[:]

    def failed(self, call: str, exc: BaseException) -> int:
        """A Python exception in an FMI call: fmi2Fatal, logged as the wrapper logs it."""
        self.forward_log()
        self.log.append(f"[Fatal] Fatal py exception encountered: [{call}] PyObject_CallMethod\n{exc!r}")
        return FATAL

    def call(self, call: str, method: str, *args: Any) -> Any:
        """A life-cycle or setter call: raise as FMPy does on fmi2Error / fmi2Fatal."""
        try:
            result = getattr(self.obj, method)(*args)
        except Exception as exc:
            self.failed(call, exc)
            raise RuntimeError(f"{call} failed with status fmi2Fatal") from exc
        if self.queue:
            self.forward_log()
        return result

    # the calls FmuInstance makes through FMPy's slave objects

    def setupExperiment(self, startTime: float = 0.0, stopTime: float | None = None, tolerance=None) -> None:
        self.call("setupExperiment", "setup_experiment", startTime, stopTime, tolerance)

    def enterInitializationMode(self) -> None:
        self.call("enterInitializationMode", "enter_initialization_mode")

    def exitInitializationMode(self) -> None:
        self.call("exitInitializationMode", "exit_initialization_mode")

    def terminate(self) -> None:
        self.call("terminate", "terminate")

    def freeInstance(self) -> None:
        self.obj = None

    def setReal(self, vr, values) -> None:
        self.call("setReal", "set_real", list(vr), [float(v) for v in values])

    def setInteger(self, vr, values) -> None:
        self.call("setInteger", "set_integer", list(vr), [int(v) for v in values])

    def setBoolean(self, vr, values) -> None:
        self.call("setBoolean", "set_boolean", list(vr), [bool(v) for v in values])

    def setString(self, vr, values) -> None:
        self.call("setString", "set_string", list(vr), [str(v) for v in values])

    def serializeFMUState(self, state: list) -> bytes:
        return bytes(self.call("SerializeFMUstate", "_fmu_state_to_bytes", state[0]))

    def deserializeFMUState(self, blob: bytes) -> list:
        return [self.call("DeSerializeFMUstate", "_fmu_state_from_bytes", bytes(blob))]


# The hot-path functions, with the argument lists `InProcessAdapter.real_args` lays out once.


def _get_reals(slave: PythonFmuSlave, vrs: list, view: np.ndarray) -> int:
    try:
        view[:] = slave.obj.get_real(vrs)
    except Exception as exc:
        return slave.failed("getReal", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _set_reals(slave: PythonFmuSlave, vrs: list, view: np.ndarray) -> int:
    try:
        slave.obj.set_real(vrs, view.tolist())
    except Exception as exc:
        return slave.failed("setReal", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _read_array(slave: PythonFmuSlave, read: Callable[[], None]) -> int:
    try:
        read()
    except Exception as exc:
        return slave.failed("getReal", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _write_array(slave: PythonFmuSlave, write: Callable[[], None]) -> int:
    try:
        write()
    except Exception as exc:
        return slave.failed("setReal", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _do_step(slave: PythonFmuSlave, t: float, h: float, no_prior: int) -> int:
    try:
        ok = slave.obj.do_step(t, h)
    except Exception as exc:
        return slave.failed("doStep", exc)
    if slave.queue:
        slave.forward_log()
    return OK if ok else DISCARD


def _get_state(slave: PythonFmuSlave, holder: list) -> int:
    try:
        holder[0] = slave.obj._get_fmu_state()
    except Exception as exc:
        return slave.failed("_get_fmu_state", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _set_state(slave: PythonFmuSlave, holder: list) -> int:
    try:
        slave.obj._set_fmu_state(holder[0])
    except Exception as exc:
        return slave.failed("_set_fmu_state", exc)
    if slave.queue:
        slave.forward_log()
    return OK


def _free_state(slave: PythonFmuSlave, holder: list) -> int:
    holder[0] = None
    return OK


def _same(state: Any) -> Any:
    return state


class InProcessAdapter(Fmi2Adapter):
    """FMI 2 co-simulation calls of a pythonfmu FMU, made on its slave object in this interpreter.

    `PythonFmuSlave` answers the FMPy slave methods the FMI 2 adapter calls (initialisation,
    typed setters, state serialisation); only the hot-path functions differ."""

    runtime = "in-process"
    use_arrays = True  # the array protocol where the slave offers it (tests compare with it off)
    input_derivatives = False  # pythonfmu has no fmi2SetRealInputDerivatives
    frees_states = False  # a state is a Python object: the snapshot replaced is garbage-collected
    overwrites_states = True  # a state is a holder [snapshot]: _get_state puts the new snapshot in it
    state_ref = staticmethod(_same)

    def __init__(self, slave: PythonFmuSlave):
        self.slave = slave
        self.component = slave
        self.get_reals: Callable[..., int] = _get_reals
        self.set_reals: Callable[..., int] = _set_reals
        self.raw_do_step: Callable[..., int] = _do_step
        self.get_state: Callable[..., int] = _get_state
        self.set_state: Callable[..., int] = _set_state
        self.free_state: Callable[..., int] = _free_state
        self.step_args = ()

    @classmethod
    def instantiate(cls, md: Any, unzip: str, name: str, log: LogSink) -> PythonFmuSlave:
        return PythonFmuSlave(unzip, name, log)

    def real_args(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        return (self.slave, list(vrs)[:n_vr], np.ctypeslib.as_array(buffer)[:n_values])

    def real_transfers(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        """The slave's array protocol for this group where it offers it (`cosim_real_arrays`),
        else pythonfmu's list contract (`get_real(list)` → list, `set_real(list, list)`)."""
        args = self.real_args(vrs, n_vr, buffer, n_values)
        arrays = self.real_arrays(args[1], args[2]) if self.use_arrays else None
        if arrays is None:
            return self.get_reals, args, self.set_reals, args
        read, write = arrays
        return _read_array, (self.slave, read), _write_array, (self.slave, write)

    def real_arrays(
        self, vrs: list, view: np.ndarray
    ) -> tuple[Callable[[], None], Callable[[], None]] | None:
        """(read, write) that the slave object offers for value references `vrs` and the float64
        array `view` (one value each), or None: `cosim_real_arrays(vrs, view)` of a slave that has
        it (docs/interface.md, "FMI runtimes"). A slave whose offer fails or answers something else
        keeps the list contract."""
        offer = getattr(self.slave.obj, ARRAY_PROTOCOL, None)
        if offer is None or len(view) != len(vrs):
            return None
        try:
            arrays = offer(list(vrs), view)
        except Exception:
            arrays = None
        if self.slave.queue:
            self.slave.forward_log()
        if isinstance(arrays, tuple) and len(arrays) == 2 and all(callable(f) for f in arrays):
            return arrays
        return None

    def new_state(self) -> list:
        return [None]
