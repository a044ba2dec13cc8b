"""What differs between FMI 2.0 and FMI 3.0 co-simulation, behind one small interface per version.

`FmuInstance` (cosim/fmu.py) talks to an adapter: instantiate, the raw get/set of reals by value
reference (laid out once per variable group, `real_transfers`), doStep, get/set/free/serialise
the FMU state, input derivatives, the initialisation calls, typed parameter setters and the
status names. The raw functions are FMPy's ctypes functions, exposed as attributes so the hot
path calls them without a Python layer in between.
"""

from __future__ import annotations

import collections
import ctypes
import itertools
import logging
import weakref
from collections.abc import Callable
from typing import Any

from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2FMUstate
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3FMUState

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


class LogSink(collections.deque):
    """An instance's recent FMU log lines (a deque that can be weakly referenced).

    Each line also goes to the `cosim.fmu` logger at INFO (`cosim run --fmu-log` shows them).
    """

    instance = ""

    def append(self, line: str) -> None:
        super().append(line)
        _FMU_LOG.info("%s: %s", self.instance, line)


_FMU_LOG = logging.getLogger("cosim.fmu")


def _message(status: int, message: bytes | None) -> str:
    return f"[{STATUS_NAMES.get(status, status)}] {(message or b'').decode(errors='replace')}"


class FmiAdapter:
    """The calls of one FMI version on one instantiated slave (see the module docstring)."""

    version = ""
    prefix = ""  # of status names: fmi2OK, fmi3Error
    runtime = "binary"  # the FMU's own binary, loaded by FMPy (cosim.pythonfmu_runtime: in-process)
    input_derivatives = False  # fmi2SetRealInputDerivatives exists
    # the raw functions of the hot path, by the attribute that holds them
    FUNCTIONS: dict[str, str] = {}

    def __init__(self, slave: Any):
        self.slave = slave
        self.component = slave.component
        functions = slave._functions
        self.get_reals: Callable[..., int] = functions[self.FUNCTIONS["get_reals"]]
        self.set_reals: Callable[..., int] = functions[self.FUNCTIONS["set_reals"]]
        self.raw_do_step: Callable[..., int] = functions[self.FUNCTIONS["raw_do_step"]]
        self.get_state: Callable[..., int] = functions[self.FUNCTIONS["get_state"]]
        self.set_state: Callable[..., int] = functions[self.FUNCTIONS["set_state"]]
        self.free_state: Callable[..., int] = functions[self.FUNCTIONS["free_state"]]
        self.step_args: tuple = ()  # appended to doStep(component, t, h, noSetPrior)

    SLAVE: Any = None  # FMPy's slave class
    state_ref: Callable[[Any], Any] = staticmethod(ctypes.byref)  # what get/free_state take
    frees_states = True  # a saved state must be freed before the next is saved (FMU memory)
    # get_state(component, state_ref(s)) may be given the last saved state `s` again and replaces
    # its snapshot (FmuInstance then keeps one state object for good); False: a new one each time
    overwrites_states = False

    @classmethod
    def instantiate(cls, md: Any, unzip: str, name: str, log: LogSink) -> Any:
        """An instantiated FMPy slave of the FMU extracted to `unzip`, logging into `log`."""
        slave = cls.SLAVE(
            guid=md.guid,
            unzipDirectory=unzip,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        cls._instantiate(slave, log, md)
        return slave

    @staticmethod
    def _instantiate(slave: Any, log: LogSink, md: Any) -> None:
        raise NotImplementedError

    def real_args(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        """Arguments of get_reals/set_reals for these value references and value buffer."""
        raise NotImplementedError

    def real_transfers(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        """(get, its arguments, set, its arguments) of one variable group, laid out once:
        get(*arguments) fills `buffer` with the values of `vrs`, set(*arguments) sends them from
        it; both return the FMI status. Here the raw getter and setter of the FMI version."""
        args = self.real_args(vrs, n_vr, buffer, n_values)
        return self.get_reals, args, self.set_reals, args

    def new_state(self) -> Any:
        raise NotImplementedError

    def incomplete_step(self) -> float | None:
        """After doStep: the time an FMU stopped at if it returned early or asked to terminate."""
        return None

    def initialization_calls(self, start: float, stop: float | None) -> list[tuple[str, Callable, dict]]:
        """(call name, function, keyword arguments) up to and including enterInitializationMode."""
        raise NotImplementedError

    def setter(self, kind: str) -> Callable:
        """FMPy's setter of a variable type (`Real`, `Float64`, `Integer`, `Enumeration`, …)."""
        raise NotImplementedError

    def input_derivative_function(self) -> Callable[..., int]:
        raise NotImplementedError(f"input derivatives exist only in FMI 2 co-simulation (FMI {self.version})")

    def serialize(self, state: Any) -> bytes:
        return bytes(self.slave.serializeFMUState(state))

    def deserialize(self, blob: bytes) -> Any:
        return self.slave.deserializeFMUState(blob)

    def status(self, status: int) -> str:
        return self.prefix + STATUS_NAMES.get(status, str(status))


class Fmi2Adapter(FmiAdapter):
    version = "2.0"
    prefix = "fmi2"
    input_derivatives = True
    FUNCTIONS = {
        "get_reals": "fmi2GetReal",
        "set_reals": "fmi2SetReal",
        "raw_do_step": "fmi2DoStep",
        "get_state": "fmi2GetFMUstate",
        "set_state": "fmi2SetFMUstate",
        "free_state": "fmi2FreeFMUstate",
    }

    SLAVE = FMU2Slave

    @staticmethod
    def _instantiate(slave: Any, log: LogSink, md: Any) -> None:
        callbacks = fmi2_callbacks(log, formats=not passes_raw_messages(md))
        slave.instantiate(callbacks=callbacks, loggingOn=True)
        slave._cosim_callbacks = callbacks  # keep the ctypes callbacks alive

    def real_args(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        return (self.component, vrs, n_vr, buffer)

    def new_state(self) -> Any:
        return fmi2FMUstate()

    def initialization_calls(self, start: float, stop: float | None) -> list[tuple[str, Callable, dict]]:
        return [
            ("setupExperiment", self.slave.setupExperiment, {"startTime": start, "stopTime": stop}),
            ("enterInitializationMode", self.slave.enterInitializationMode, {}),
        ]

    def setter(self, kind: str) -> Callable:
        name = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger"}.get(
            kind, "set" + kind
        )
        return getattr(self.slave, name)

    def input_derivative_function(self) -> Callable[..., int]:
        return self.slave._functions["fmi2SetRealInputDerivatives"]


class Fmi3Adapter(FmiAdapter):
    version = "3.0"
    prefix = "fmi3"
    FUNCTIONS = {
        "get_reals": "fmi3GetFloat64",
        "set_reals": "fmi3SetFloat64",
        "raw_do_step": "fmi3DoStep",
        "get_state": "fmi3GetFMUState",
        "set_state": "fmi3SetFMUState",
        "free_state": "fmi3FreeFMUState",
    }

    def __init__(self, slave: Any):
        super().__init__(slave)
        # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
        self._flags = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        self.step_args = tuple(ctypes.byref(f) for f in self._flags)

    SLAVE = FMU3Slave

    @staticmethod
    def _instantiate(slave: Any, log: LogSink, md: Any) -> None:
        slave.instantiate(loggingOn=True, logMessage=_fmi3_logger(log))

    def real_args(self, vrs: Any, n_vr: int, buffer: Any, n_values: int) -> tuple:
        return (self.component, vrs, n_vr, buffer, n_values)

    def new_state(self) -> Any:
        return fmi3FMUState()

    def incomplete_step(self) -> float | None:
        flags = self._flags
        return flags[3].value if (flags[1].value or flags[2].value) else None

    def initialization_calls(self, start: float, stop: float | None) -> list[tuple[str, Callable, dict]]:
        return [
            (
                "enterInitializationMode",
                self.slave.enterInitializationMode,
                {"startTime": start, "stopTime": stop},
            )
        ]

    def setter(self, kind: str) -> Callable:
        return getattr(self.slave, "set" + ("Int64" if kind == "Enumeration" else kind))


def adapter_class(fmi3: bool) -> type[Fmi2Adapter] | type[Fmi3Adapter]:
    return Fmi3Adapter if fmi3 else Fmi2Adapter


# FMPy's native logger proxy (it formats the variadic arguments ctypes cannot pass) keeps ONE
# global Python target: the logger of the last callbacks it was given. A per-instance target would
# be freed with its instance and leave the proxy calling freed memory (a segfault in whichever FMU
# logs next, ours or not). So every instance shares this module-level logger, which lives as long
# as the process, and routes each message by the instance's componentEnvironment.
_LOG_SINKS: weakref.WeakValueDictionary[int, LogSink] = weakref.WeakValueDictionary()
_LOG_IDS = itertools.count(1)


def _route_fmi2_message(env, instance, status, category, message):
    text = _message(status, message)
    sink = _LOG_SINKS.get(env or 0)
    if sink is not None:
        sink.append(text)
    else:  # an FMU instantiated by someone else with FMPy's default callbacks: print as FMPy does
        print(text)


_FMI2_LOGGER = fmi2CallbackLoggerTYPE(_route_fmi2_message)


def passes_raw_messages(md: Any) -> bool:
    """Whether the FMU hands its logger the message text as the printf format, with no arguments.

    pythonfmu's FMI 2 wrapper does (any version): through FMPy's formatting proxy a '%' in a
    message (a file name, a percentage) would be read as a conversion with no argument behind it
    (a crash). Such messages are taken as they come; every other FMU's are formatted, as FMI 2 says.
    """
    return (getattr(md, "generationTool", None) or "").strip().lower().startswith("pythonfmu")


def fmi2_callbacks(log: LogSink, formats: bool = True) -> fmi2CallbackFunctions:
    """Callbacks routing the instance's messages into `log`; `formats`: through FMPy's printf proxy."""
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE

    key = next(_LOG_IDS)
    _LOG_SINKS[key] = log
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _FMI2_LOGGER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = key
    if formats:
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:
            pass  # without the native proxy, messages arrive unformatted but still arrive
    return callbacks


def _fmi3_logger(log: collections.deque) -> Callable:
    def logger(env, status, category, message):
        log.append(_message(status, message))

    return logger
