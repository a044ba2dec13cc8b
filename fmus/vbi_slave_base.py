"""The FMI 2.0 plumbing every pythonfmu slave script of ours shares: declared parameters, one Real
vector indexed by value reference, guarded FMI calls, array-copy FMU states.

`cosim build` bundles this file into each FMU under a name that carries its content hash
(`vbi_slave_base_<sha256[:16]>`) and rewrites the scripts' `from vbi_slave_base import ...` to
that name (cosim/build.py). pythonfmu loads every FMU into the host's one interpreter with one
`sys.modules`: FMUs built from the same base then share one module, which is harmless, and FMUs
built from different bases each import their own instead of whichever copy came first.

No Python exception leaves an FMI call (pythonfmu 0.7 would corrupt the instance, docs/interface.md):
errors are logged with status error, invalid parameters give NaN outputs and make every doStep
return fmi2Discard.
"""

from __future__ import annotations

import pickle
import sys
from dataclasses import fields
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

# FMI unit definitions (SI base-unit exponents) for the unit attributes; FMI 2 exponents are
# integers, so N/m^1.5 is declared without a BaseUnit
UNITS: dict[str, dict[str, int] | None] = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {},
    "rad/s": {"s": -1},
    "rad/s2": {"s": -2},
    "kg": {"kg": 1},
    "kg/m": {"kg": 1, "m": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m2": {"kg": 1, "m": 3, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2},
    "N/m1.5": None,
}

INSTANTIATED, INITIALIZING, STEPPING = "instantiated", "initializing", "stepping"

# pythonfmu 0.7's C wrapper (findClass) releases, at every instantiation, one reference to the
# slave module's __dict__ that it does not own (docs/interface.md). The dict of a script with few
# functions is then freed at the second instantiation and the process crashes; each instance holds
# one reference to its script's namespace here to make up for it.
_MODULE_DICT_REFERENCES: list[dict] = []


class UnitReal(Real):
    """pythonfmu Real with a `unit` attribute (pythonfmu 0.7 has none)."""

    def __init__(self, name: str, unit: str = "", **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        if self.unit:
            node.find("Real").set("unit", self.unit)
        return node


class SlaveBase(Fmi2Slave):
    """Base of our slave classes. A subclass sets `parameters_class` (a frozen dataclass whose
    fields, with `unit` and `description` metadata, are the parameters, tuple fields being arrays
    `name[i]`), registers its inputs and outputs in `_register_interface` with `_register_array`,
    and implements `_initialize()` (build the model if needed, set its initial state, publish),
    `_rebuild(parameters)` (the model of a restored state's parameters) and `do_step`.

    Parameters are only stored when set; the model is built when initialisation needs it and
    rebuilt only if a parameter changed. States are array copies: restoring one never rebuilds
    the model unless its parameters differ.
    """

    parameters_class: type

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        module = sys.modules.get(type(self).__module__)
        if module is not None:
            _MODULE_DICT_REFERENCES.append(vars(module))
        self._ints: dict[int, int] = {}
        self._strings: dict[int, str] = {}
        self._parameter_vrs: dict[str, list[int]] = {}
        self._slices: dict[str, slice] = {}
        self._starts: list[float] = []  # Real start values by value reference (NaN for other types)
        self._kinds: list[str] = []  # "parameter", "input", "output" or "other" by value reference
        defaults = self.parameters_class()
        for f in fields(self.parameters_class):
            value = getattr(defaults, f.name)
            items = (
                [(f"{f.name}[{i}]", v) for i, v in enumerate(value)]
                if isinstance(value, tuple)
                else [(f.name, value)]
            )
            self._parameter_vrs[f.name] = [
                self._register(name, start, Fmi2Causality.parameter, f.metadata) for name, start in items
            ]
        self._register_interface()
        self._reals = np.array(self._starts)
        kinds = np.array(self._kinds)
        del self._starts, self._kinds
        self._is_real = kinds != "other"
        self._settable_initially = (kinds == "parameter") | (kinds == "input")
        self._settable_stepping = kinds == "input"
        self._output_vrs = np.flatnonzero(kinds == "output")
        self._phase = INSTANTIATED
        self._model = None
        self._model_parameters = None
        self._outputs_stale = True
        self._error: str | None = None  # why the model cannot run (invalid parameters)
        self._index_cache: dict[tuple, tuple] = {}  # value references -> (index, checks), see _lookup
        self._others: tuple[dict, dict] | None = None  # Integer and String values, see _get_fmu_state

    # registration

    def _register_interface(self) -> None:
        """Register the inputs and outputs (after the parameters)."""
        raise NotImplementedError

    def _register(self, name, start, causality, metadata) -> int:
        """Register one scalar variable; its type follows the type of `start`."""
        vr = len(self.vars)
        text = metadata.get("description") or None
        if isinstance(start, float):
            parameter = causality == Fmi2Causality.parameter
            self.register_variable(
                UnitReal(
                    name,
                    unit=metadata.get("unit", ""),
                    causality=causality,
                    variability=Fmi2Variability.fixed if parameter else Fmi2Variability.continuous,
                    description=text,
                    getter=lambda: float(self._reals[vr]),
                    setter=lambda value: self._set_reals([vr], [value]),
                )
            )
            self._starts.append(start)
            self._kinds.append("parameter" if parameter else causality.name)
        else:
            store, cls = (self._ints, Integer) if isinstance(start, int) else (self._strings, String)
            store[vr] = start
            self.register_variable(
                cls(
                    name,
                    causality=causality,
                    variability=Fmi2Variability.fixed,
                    description=text,
                    getter=lambda: store[vr],
                    setter=lambda value: self._set_other(store, vr, value),
                )
            )
            self._starts.append(np.nan)
            self._kinds.append("other")
        return vr

    def _register_array(self, name, size, unit, text, causality) -> None:
        """Register the Reals `name[0]` … `name[size-1]` (or the scalar `name` for size None)."""
        first = len(self.vars)
        metadata = {"unit": unit, "description": text}
        if size is None:
            self._register(name, 0.0, causality, metadata)
            size = 1
        else:
            for i in range(size):
                self._register(f"{name}[{i}]", 0.0, causality, metadata)
        self._slices[name] = slice(first, first + size)

    def _reserve_slot(self) -> int:
        """One Real slot past the variables (not a variable): where a model's unpublished rows go."""
        self._starts.append(np.nan)
        self._kinds.append("other")
        return len(self._starts) - 1

    def to_xml(self, model_options=None):
        """The model description, with the <UnitDefinitions> that the unit attributes refer to."""
        root = super().to_xml(model_options or {})
        used = sorted({v.unit for v in self.vars.values() if isinstance(v, UnitReal) and v.unit})
        if used:
            definitions = Element("UnitDefinitions")
            for unit in used:
                node = SubElement(definitions, "Unit", name=unit)
                exponents = UNITS[unit]
                if exponents is not None:
                    SubElement(node, "BaseUnit", {k: str(e) for k, e in exponents.items()})
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, definitions)
        return root

    # FMI calls. No exception may leave one: errors are logged with status error.

    def get_real(self, vrs):
        try:
            index, all_real, all_inputs, _ = self._lookup(vrs)
            if self._outputs_stale and self._phase != STEPPING and self._initializes_on_read(all_inputs):
                self._initialize()
            if not all_real:
                wrong = ~self._is_real[index]
                self._log_error(f"getReal: {self._names(index[wrong])} are not Real variables")
            return self._reals[index].tolist()  # NaN in the slots of other types
        except Exception as err:
            self._log_error(f"getReal failed: {err!r}")
            return [float("nan")] * len(vrs)

    def _initializes_on_read(self, all_inputs: bool) -> bool:
        """Whether a getReal of stale outputs before stepping (all of them inputs or not) first
        brings them up to date, so that a master can iterate the initial loop."""
        return self._phase == INITIALIZING

    def set_real(self, vrs, values):
        try:
            index, _, all_inputs, _ = self._lookup(vrs)
            if all_inputs and self._phase == STEPPING:  # the master's path: no checks left to do
                self._reals[index] = values
                return
            self._set_reals(vrs, values)
        except Exception as err:
            self._log_error(f"setReal failed: {err!r}")

    # The array protocol of the in-process runtime (cosim/pythonfmu_runtime.py, docs/interface.md
    # "FMI runtimes"): the host lays out a group of value references and a float64 array once and
    # then moves the values through the array, without lists and per-call look-ups.

    array_transfers = False  # a subclass opts in with True (its get_real/set_real must be these)

    def cosim_real_arrays(self, vrs, values):
        """(read, write) for the Reals `vrs` and the float64 array `values` (one slot per value
        reference), or None where this class does not offer them: read() puts into `values` what
        get_real(vrs) would return, write() does what set_real(vrs, values.tolist()) would, with
        the same side effects (initialisation on read, log lines), because whatever is not the
        master's plain path (stale outputs before stepping, a variable that is not an input while
        stepping) goes through get_real / set_real themselves."""
        cls = type(self)
        if not (
            cls.array_transfers and cls.get_real is SlaveBase.get_real and cls.set_real is SlaveBase.set_real
        ):
            return None
        vrs = [int(vr) for vr in vrs]
        try:
            index, all_real, all_inputs, _ = self._lookup(vrs)
        except ValueError:
            return None  # an unknown value reference: the list path logs it at every call
        if not all_real or values.dtype != np.float64 or values.shape != (len(vrs),):
            return None
        index = index.copy()  # the host keeps it; the cache may drop its own
        reals = self._reals  # allocated once: restoring a state copies into it
        take = reals.take

        def read() -> None:
            if self._outputs_stale and self._phase != STEPPING:
                values[:] = self.get_real(vrs)  # may initialise first, as a getReal does
            else:
                take(index, None, values, "clip")  # `index` is in range: clip never clips

        def write() -> None:
            if all_inputs and self._phase == STEPPING:
                reals[index] = values
            else:
                self.set_real(vrs, values.tolist())

        return read, write

    def _lookup(self, vrs) -> tuple[np.ndarray, bool, bool, bool]:
        """(index array, all Real?, all inputs?, all settable before stepping?) of a list of value
        references, cached: a master sets and gets the same lists every step."""
        key = tuple(vrs)
        found = self._index_cache.get(key)
        if found is None:
            index = np.asarray(key, dtype=np.intp)
            if index.size and (index.min() < 0 or index.max() >= len(self.vars)):
                raise ValueError(f"unknown value reference in {list(key)}")
            found = (
                index,
                bool(self._is_real[index].all()),
                bool(self._settable_stepping[index].all()),
                bool(self._settable_initially[index].all()),
            )
            if len(self._index_cache) >= 64:
                self._index_cache.clear()
            self._index_cache[key] = found
        return found

    def _set_reals(self, vrs, values) -> None:
        index = np.asarray(vrs, dtype=np.intp)
        values = np.asarray(values, dtype=float)
        allowed = (self._settable_stepping if self._phase == STEPPING else self._settable_initially)[index]
        if not allowed.all():
            when = "after initialisation" if self._phase == STEPPING else "(outputs or not Real)"
            self._log_error(f"setReal: {self._names(index[~allowed])} cannot be set {when}; ignored")
            index, values = index[allowed], values[allowed]
        self._reals[index] = values
        if self._phase != STEPPING:
            self._outputs_stale = True

    def _set_other(self, store: dict, vr: int, value) -> None:
        if self._phase == STEPPING:
            name = self.vars[vr].name
            self._log_error(f"{name} is a fixed parameter and cannot be set after initialisation; ignored")
            return
        store[vr] = type(store[vr])(value)
        self._others = None
        self._outputs_stale = True

    def get_integer(self, vrs):
        return self._guarded(Fmi2Slave.get_integer, vrs, fallback=[0] * len(vrs))

    def set_integer(self, vrs, values):
        self._guarded(Fmi2Slave.set_integer, vrs, values)

    def get_string(self, vrs):
        return self._guarded(Fmi2Slave.get_string, vrs, fallback=[""] * len(vrs))

    def set_string(self, vrs, values):
        self._guarded(Fmi2Slave.set_string, vrs, values)

    def get_boolean(self, vrs):
        return self._guarded(Fmi2Slave.get_boolean, vrs, fallback=[False] * len(vrs))

    def set_boolean(self, vrs, values):
        self._guarded(Fmi2Slave.set_boolean, vrs, values)

    def enter_initialization_mode(self):
        self._phase = INITIALIZING
        self._outputs_stale = True

    def exit_initialization_mode(self):
        try:
            self._initialize()
        except Exception as err:
            self._fail(f"initialisation failed: {err!r}")
        self._phase = STEPPING

    def _guarded(self, method, vrs, values=None, fallback=None):
        """Call a default pythonfmu accessor, logging instead of raising."""
        try:
            return method(self, vrs) if values is None else method(self, vrs, values)
        except Exception as err:
            self._log_error(f"{method.__name__} failed: {err!r}")
            return fallback

    def _log_error(self, message: str) -> None:
        self.log(message, Fmi2Status.error)

    def _names(self, index) -> list[str]:
        return [self.vars[int(vr)].name if int(vr) in self.vars else f"#{int(vr)}" for vr in index]

    # model

    def _parameters(self):
        """The parameters as set (an instance of `parameters_class`)."""
        values = {}
        for f in fields(self.parameters_class):
            kind = type(f.default[0] if isinstance(f.default, tuple) else f.default)
            store = self._reals if kind is float else (self._ints if kind is int else self._strings)
            items = tuple(kind(store[vr]) for vr in self._parameter_vrs[f.name])
            values[f.name] = items if isinstance(f.default, tuple) else items[0]
        return self.parameters_class(**values)

    def _initialize(self) -> None:
        """(Re)build the model if a parameter changed, set its initial state, publish its outputs;
        invalid parameters go to `_fail`."""
        raise NotImplementedError

    def _rebuild(self, parameters) -> None:
        """Build the model of `parameters` (a restored state's) and lay out its inputs and outputs."""
        raise NotImplementedError

    def _fail(self, message: str) -> None:
        """The model cannot run: log why, drop it, NaN outputs; every doStep is discarded."""
        self._error = message
        self._model, self._model_parameters = None, None
        self._log_error(message)
        self._reals[self._output_vrs] = np.nan

    # FMU state: array copies, pickled when serialised

    def _extra_state(self) -> tuple:
        """What a subclass saves besides the Real vector and the model state."""
        return ()

    def _restore_extra(self, extra: tuple) -> None:
        pass

    def _get_fmu_state(self):
        """(phase, Reals, (Integers, Strings), outputs stale?, error, parameters the model was built
        from or None, model state or None, `_extra_state()`): a plain tuple, the cheapest to make.
        Two array copies; the Integer and String dicts change only before stepping and are shared
        by the snapshots taken between changes (restoring never mutates them)."""
        try:
            if self._others is None:
                self._others = (dict(self._ints), dict(self._strings))
            model = None if self._model is None else self._model.get_state()
            return (
                self._phase,
                self._reals.copy(),
                self._others,
                self._outputs_stale,
                self._error,
                self._model_parameters,
                model,
                self._extra_state(),
            )
        except Exception as err:
            self._log_error(f"getFMUstate failed: {err!r}")
            return None

    def _set_fmu_state(self, state):
        try:
            phase, reals, others, stale, error, parameters, model, extra = state
            self._reals[...] = reals  # np.copyto's bits, without its dispatch
            if others is not self._others:
                self._ints.update(others[0])
                self._strings.update(others[1])
                self._others = others
            self._phase, self._outputs_stale, self._error = phase, stale, error
            if extra:
                self._restore_extra(extra)
            if parameters is None:
                self._model, self._model_parameters = None, None
                return
            if parameters is not self._model_parameters and parameters != self._model_parameters:
                # a state of an instance with other parameters (e.g. deserialised into a fresh one)
                self._model, self._model_parameters = None, None
                self._rebuild(parameters)
            self._model.set_state(model)
        except Exception as err:
            self._fail(f"setFMUstate failed: {err!r}")

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:
            return pickle.dumps(None)  # restoring it logs the error

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            return pickle.loads(data)
        except Exception:
            return None  # restoring it logs the error
