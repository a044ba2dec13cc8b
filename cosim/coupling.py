"""The coupling graph: connections (cosim.connections) resolved once against loaded instances.

`CouplingGraph` validates names and causalities and builds, for each instance, one input and one
output VariableGroup plus the index arrays that move values between those groups and the vector
of connection values with numpy fancy indexing (no per-variable loops when iterating). It owns the
one implementation of a sweep (`Sweep`): set inputs, doStep, read outputs, instance by instance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from cosim.connections import Connection, SignalSource
from cosim.errors import ConfigurationError, FmuError, NonFiniteOutputError
from cosim.fmu import FmuInstance, VariableGroup

__all__ = ["Connection", "SignalSource", "CouplingGraph", "InstancePorts", "Sweep", "InputTiming"]

TARGET_CAUSALITIES = ("input", "parameter")
_NO_SIGNALS = np.empty(0)
_NO_SIGNALS.flags.writeable = False
SOURCE_CAUSALITIES = ("output",)


@dataclass
class InstancePorts:
    """How one instance exchanges values: its groups and the index arrays into the connection vector."""

    inputs: VariableGroup | None
    outputs: VariableGroup | None
    in_coupled_pos: np.ndarray  # positions in `inputs` fed by instance connections ...
    in_coupled_conn: np.ndarray  # ... and the connection indices feeding them
    in_signal_pos: np.ndarray  # positions in `inputs` fed by signals ...
    in_signal_idx: np.ndarray  # ... and the indices into the signal-value vector
    out_conn: np.ndarray  # connections whose source is this instance ...
    out_pos: np.ndarray  # ... and their positions in `outputs`
    input_buffer: np.ndarray  # inputs assembled here (for identity groups: the group's `view`)


class CouplingGraph:
    """Validated connections among `instances` and `signals`, with per-instance ports.

    `extra_outputs` maps instance names to variables read after every step besides the connection
    sources (e.g. the compatibility pairs), so that each instance still has one output group.
    """

    def __init__(
        self,
        instances: Sequence[FmuInstance],
        connections: Sequence[Connection],
        signals: Sequence[SignalSource] = (),
        extra_outputs: Mapping[str, Sequence[str]] | None = None,
    ):
        self.instances = {inst.name: inst for inst in instances}
        if len(self.instances) != len(instances):
            raise ConfigurationError("two FMU instances share a name")
        self.signals = {sig.name: sig for sig in signals}
        if len(self.signals) != len(signals) or set(self.signals) & set(self.instances):
            raise ConfigurationError("signal names must be unique and differ from instance names")
        self.connections = [c for c in connections if c.source in self.instances]
        self.signal_connections = [c for c in connections if c.source in self.signals]
        self._validate(connections)
        n = len(self.connections)
        self.scale = np.array([c.scale for c in self.connections], dtype=float)
        self.offset = np.array([c.offset for c in self.connections], dtype=float)
        self.quantities = [c.quantity for c in self.connections]
        self._signal_scale = np.array([c.scale for c in self.signal_connections], dtype=float)
        self._signal_offset = np.array([c.offset for c in self.signal_connections], dtype=float)
        self._signal_slices = self._signal_layout()
        extra = {name: list(vars_) for name, vars_ in (extra_outputs or {}).items()}
        self.ports = {name: self._ports(inst, extra.get(name, [])) for name, inst in self.instances.items()}
        self.size = n

    # ---------------------------------------------------------------- values

    def signal_values(self, t: float) -> np.ndarray:
        """Target values of all signal connections at time t (each signal function called once)."""
        if not self.signal_connections:
            return _NO_SIGNALS  # read only (a sweep copies from it)
        values = np.empty(len(self.signal_connections))
        for signal, conn, elements in self._signal_slices:
            values[conn] = signal.evaluate(t)[elements]
        return self._signal_scale * values + self._signal_offset

    def sweep(
        self,
        order: Sequence[str],
        iterated: np.ndarray,
        *,
        reads_latest: bool,
        rollback: bool,
        timing: Callable[[FmuInstance, VariableGroup], InputTiming | None] | None = None,
    ) -> Sweep:
        """The sweep over the instances in `order` (see `Sweep`)."""
        return Sweep(self, order, iterated, reads_latest=reads_latest, rollback=rollback, timing=timing)

    def output_position(self, name: str, variable: str) -> int:
        """Position of `variable` in instance `name`'s output group."""
        group = self.ports[name].outputs
        if group is None or variable not in group.names:
            raise ConfigurationError(f"{name}.{variable} is not read by the master")
        return group.names.index(variable)

    # ---------------------------------------------------------------- building

    def _validate(self, connections: Sequence[Connection]) -> None:
        targets = set()
        for c in connections:
            if c.source not in self.instances and c.source not in self.signals:
                raise ConfigurationError(f"connection {c}: unknown source {c.source!r}")
            if c.target not in self.instances:
                raise ConfigurationError(f"connection {c}: unknown target instance {c.target!r}")
            key = (c.target, c.target_var)
            if key in targets:
                raise ConfigurationError(f"{c.target}.{c.target_var} is driven by more than one connection")
            targets.add(key)
            target_var = self.instances[c.target].variable(c.target_var)
            if target_var.causality not in TARGET_CAUSALITIES:
                raise FmuError(
                    f"connection {c}: target {c.target}.{c.target_var} has causality "
                    f"{target_var.causality}; it must be an input or a tunable parameter"
                )
            if target_var.causality == "parameter" and target_var.variability != "tunable":
                raise FmuError(
                    f"connection {c}: target {c.target}.{c.target_var} is a {target_var.variability} "
                    "parameter; only inputs and tunable parameters can change during the run"
                )
            if c.source in self.instances:
                source_var = self.instances[c.source].variable(c.source_var)
                if source_var.causality not in SOURCE_CAUSALITIES:
                    raise FmuError(
                        f"connection {c}: source {c.source}.{c.source_var} has causality "
                        f"{source_var.causality}; it must be an output"
                    )
            else:
                signal = self.signals[c.source]
                if not c.source_var.isdigit() or int(c.source_var) >= signal.size:
                    raise ConfigurationError(
                        f"connection {c}: signal {c.source!r} has no element {c.source_var!r}"
                    )

    def _signal_layout(self) -> list[tuple[SignalSource, np.ndarray, np.ndarray]]:
        layout = []
        for name, sig in self.signals.items():
            conn = [j for j, c in enumerate(self.signal_connections) if c.source == name]
            if conn:
                elements = [int(self.signal_connections[j].source_var) for j in conn]
                layout.append((sig, np.asarray(conn, dtype=np.intp), np.asarray(elements, dtype=np.intp)))
        return layout

    def _ports(self, inst: FmuInstance, extra: list[str]) -> InstancePorts:
        name = inst.name
        out_names: list[str] = []
        out_conn, out_pos = [], []
        for k, c in enumerate(self.connections):
            if c.source == name:
                if c.source_var not in out_names:
                    out_names.append(c.source_var)
                out_conn.append(k)
                out_pos.append(out_names.index(c.source_var))
        for var in extra:
            if var not in out_names:
                out_names.append(var)
        in_names: list[str] = []
        in_cpos, in_cconn, in_spos, in_sidx = [], [], [], []
        for k, c in enumerate(self.connections):
            if c.target == name:
                in_cpos.append(len(in_names))
                in_cconn.append(k)
                in_names.append(c.target_var)
        for j, c in enumerate(self.signal_connections):
            if c.target == name:
                in_spos.append(len(in_names))
                in_sidx.append(j)
                in_names.append(c.target_var)
        ints = lambda values: np.asarray(values, dtype=np.intp)
        inputs = inst.group(in_names) if in_names else None
        view = getattr(inputs, "view", None)
        buffer = view if view is not None else np.zeros(len(in_names))
        return InstancePorts(
            inputs=inputs,
            outputs=inst.group(out_names) if out_names else None,
            in_coupled_pos=ints(in_cpos),
            in_coupled_conn=ints(in_cconn),
            in_signal_pos=ints(in_spos),
            in_signal_idx=ints(in_sidx),
            out_conn=ints(out_conn),
            out_pos=ints(out_pos),
            input_buffer=buffer,  # the group's own value buffer when it has one: set() then copies nothing
        )


class InputTiming(Protocol):
    """What an instance is given before doStep besides the end-of-step values (schemes/input_timing.py)."""

    def before_step(self, end: np.ndarray, h: float) -> None: ...

    def accept(self, end: np.ndarray) -> None: ...


Index = slice | np.ndarray


def as_index(positions: np.ndarray | list[int]) -> Index:
    """`positions` as a slice when they step evenly (a view, copied without numpy's fancy indexing)."""
    positions = np.asarray(positions, dtype=np.intp)
    if positions.size == 0:
        return slice(0, 0)
    first = int(positions[0])
    if positions.size == 1:
        return slice(first, first + 1)
    step = int(positions[1] - positions[0])
    if step > 0 and np.array_equal(positions, first + step * np.arange(positions.size)):
        return slice(first, first + step * (positions.size - 1) + 1, step)
    return positions


class _Stage:
    """One instance's part of a sweep: its groups, index arrays and connection scales, looked up once."""

    __slots__ = (
        "inst",
        "inputs",
        "buffer",
        "in_pos",
        "in_conn",
        "coupled",
        "signal_pos",
        "signal_idx",
        "signalled",
        "outputs",
        "view",
        "out_conn",
        "out_pos",
        "scale",
        "offset",
        "plain",
        "mapped",
        "send",
        "from_x",
        "x_pos",
        "x_idx",
        "forward",
        "to_g",
        "g_pos",
        "g_out",
        "g_scale",
        "g_offset",
        "g_plain",
        "timing",
    )

    def __init__(self, graph: CouplingGraph, name: str, view: np.ndarray, timing: InputTiming | None):
        p = graph.ports[name]
        inputs = p.inputs
        self.inst, self.inputs, self.buffer = graph.instances[name], inputs, p.input_buffer
        self.timing = timing  # None: end-of-step inputs, given as they are
        self.send: Callable[[], None] | None
        if inputs is None:
            self.send = None
        elif timing is not None:
            buffer = self.buffer = np.zeros(len(inputs))  # end-of-step values; the group gets others too
            self.send = lambda: inputs.set(buffer)
        elif getattr(inputs, "view", None) is not None and p.input_buffer is inputs.view:
            self.send = inputs.flush  # inputs are assembled in the group's own buffer
        else:
            self.send = lambda: inputs.set(p.input_buffer)
        # index arrays as slices where they step evenly: the same copies, without fancy indexing
        self.in_pos, self.in_conn = as_index(p.in_coupled_pos), as_index(p.in_coupled_conn)
        self.coupled = bool(p.in_coupled_pos.size)
        self.signal_pos, self.signal_idx = as_index(p.in_signal_pos), as_index(p.in_signal_idx)
        self.signalled = bool(p.in_signal_pos.size)
        self.outputs, self.view = p.outputs, view
        self.out_conn, self.out_pos = as_index(p.out_conn), as_index(p.out_pos)
        self.mapped = bool(p.out_conn.size)
        self.scale, self.offset = graph.scale[p.out_conn], graph.offset[p.out_conn]
        self.plain = self.mapped and bool(np.all(self.scale == 1.0) and np.all(self.offset == 0.0))
        # where the inputs come from and where the outputs go in a sweep: Sweep._wire fills these
        empty = np.zeros(0)
        self.from_x = False
        self.x_pos: Index = slice(0, 0)
        self.x_idx: Index = slice(0, 0)
        self.forward: list[tuple[np.ndarray, Index, Index, np.ndarray, np.ndarray, bool]] = []
        self.to_g = False
        self.g_pos: Index = slice(0, 0)
        self.g_out: Index = slice(0, 0)
        self.g_scale, self.g_offset, self.g_plain = empty, empty, True


def _view_pair(
    target: np.ndarray, at: Index, source: np.ndarray, of: Index
) -> tuple[np.ndarray, np.ndarray] | None:
    """(target[at], source[of]) as views, made once, when both index by slices (then
    `pair[0][...] = pair[1]` is `target[at] = source[of]` without indexing anew); else None."""
    if isinstance(at, slice) and isinstance(of, slice):
        return target[at], source[of]
    return None


class Sweep:
    """One evaluation of the coupled instances in `order`: set inputs, doStep, read outputs.

    The connection values live in `values`; the entries `iterated` are the fixed-point iterate.
    With `reads_latest` (Gauss–Seidel) an instance's inputs see the values its predecessors just
    produced, otherwise (Jacobi) those of the iterate. Every instance's outputs of the last sweep
    sit side by side in `read` (`position()` finds a variable there). `timing(instance, inputs)`
    gives the input treatment of instances that do not take end-of-step values (None: they do).
    """

    def __init__(
        self,
        graph: CouplingGraph,
        order: Sequence[str],
        iterated: np.ndarray,
        *,
        reads_latest: bool,
        rollback: bool,
        timing: Callable[[FmuInstance, VariableGroup], InputTiming | None] | None = None,
    ):
        self.graph = graph
        self.order = list(order)
        self.iterated = as_index(iterated)
        self.reads_latest = reads_latest
        self.rollback = rollback
        self.values = np.zeros(graph.size)
        self.offsets: dict[str, int] = {}  # in the graph's instance order, whatever the sweep's
        size = 0
        for name in graph.instances:
            self.offsets[name] = size
            outputs = graph.ports[name].outputs
            size += len(outputs) if outputs is not None else 0
        m = len(iterated)
        # the outputs of a sweep, G(x) and a buffer for the iterate side by side (the compiled step's
        # `work`: one argument); `read` and `g` are views of it
        self.work = np.zeros(size + 2 * m)
        self.read = self.work[:size]
        self.x = self.work[size + m :]  # an iterate buffer (the compiled step iterates in place here)
        self._stages: list[_Stage] = []
        for name in self.order:
            p = graph.ports[name]
            start = self.offsets[name]
            view = self.read[start : start + (len(p.outputs) if p.outputs is not None else 0)]
            kind = timing(graph.instances[name], p.inputs) if (timing and p.inputs is not None) else None
            self._stages.append(_Stage(graph, name, view, kind))
        self._timed = [stage for stage in self._stages if stage.timing is not None]
        self.g = self.work[size : size + m]  # G(x) of the last sweep, one entry per iterated connection
        self._wire(np.asarray(iterated, dtype=np.intp))
        self._plan()
        self._small_read = self.read.size <= 64  # Python floats sum faster than numpy's reduction here
        self.read_list: list[float] = []  # `read` as Python floats after a sweep (small `read` only)
        self._labels: list[tuple[str, str]] = []
        for name in self.order:
            group = graph.ports[name].outputs
            self._labels += [(name, label) for label in (group.names if group is not None else ())]

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        """Each instance's outputs of the last sweep (views into `read`)."""
        return {name: stage.view for name, stage in zip(self.order, self._stages)}

    def position(self, name: str, variable: str) -> int:
        """Position of `name.variable` in `read`."""
        return self.offsets[name] + self.graph.output_position(name, variable)

    def _wire(self, iterated: np.ndarray) -> None:
        """Where each stage's inputs come from: the iterate `x`, or an earlier stage's outputs.

        An iterated connection's value is the iterate's entry; any other one was produced earlier
        in the same sweep (Gauss–Seidel's forward connections), so it is copied from its source's
        output view straight into the target's input buffer. Outputs feeding iterated connections
        go straight into `g`, the map's value G(x). The connection vector `values` is filled only
        when asked (`values_now`): copies and arithmetic are those of routing through it.
        """
        graph = self.graph
        position_in_x = {int(k): i for i, k in enumerate(iterated.tolist())}
        stage_of = {name: stage for name, stage in zip(self.order, self._stages)}
        rank = {name: i for i, name in enumerate(self.order)}
        for name, e in zip(self.order, self._stages):
            p = graph.ports[name]
            x_pos, x_idx = [], []
            by_source: dict[str, tuple[list[int], list[int], list[int]]] = {}
            for pos, k in zip(p.in_coupled_pos.tolist(), p.in_coupled_conn.tolist()):
                if k in position_in_x:
                    x_pos.append(pos)
                    x_idx.append(position_in_x[k])
                    continue
                source = graph.connections[k].source
                if rank[source] >= rank[name]:
                    raise ConfigurationError(
                        f"connection {graph.connections[k]} is neither iterated nor produced earlier in the sweep"
                    )
                source_ports = graph.ports[source]
                entry = by_source.setdefault(source, ([], [], []))
                entry[0].append(pos)
                entry[1].append(int(source_ports.out_pos[source_ports.out_conn.tolist().index(k)]))
                entry[2].append(k)
            e.from_x = bool(x_pos)
            e.x_pos, e.x_idx = (
                as_index(np.array(x_pos, dtype=np.intp)),
                as_index(np.array(x_idx, dtype=np.intp)),
            )
            e.forward = []
            for source, (pos, out_pos, conns) in by_source.items():
                scale, offset = graph.scale[conns], graph.offset[conns]
                plain = bool(np.all(scale == 1.0) and np.all(offset == 0.0))
                e.forward.append(
                    (
                        stage_of[source].view,
                        as_index(np.array(pos, dtype=np.intp)),
                        as_index(np.array(out_pos, dtype=np.intp)),
                        scale,
                        offset,
                        plain,
                    )
                )
            g_pos, g_out, g_conn = [], [], []
            for k, out in zip(p.out_conn.tolist(), p.out_pos.tolist()):
                if k in position_in_x:
                    g_pos.append(position_in_x[k])
                    g_out.append(out)
                    g_conn.append(k)
            e.to_g = bool(g_pos)
            e.g_pos, e.g_out = (
                as_index(np.array(g_pos, dtype=np.intp)),
                as_index(np.array(g_out, dtype=np.intp)),
            )
            e.g_scale, e.g_offset = graph.scale[g_conn], graph.offset[g_conn]
            e.g_plain = bool(np.all(e.g_scale == 1.0) and np.all(e.g_offset == 0.0))

    def _plan(self) -> None:
        """Each stage's work in a sweep as one flat tuple (`run` unpacks it: no attribute look-ups).

        Entries that a stage does not need are None. The copies and the arithmetic are exactly
        those of the stage's fields (`_Stage`); only the Python around them is less.
        """
        size = self.g.size
        plan: list[tuple] = []
        for e in self._stages:
            x_copy = None
            if e.send is not None and e.from_x:
                x_idx: Index | None = e.x_idx
                # x[whole slice] is x itself: give the array, not a view of it
                if isinstance(x_idx, slice) and x_idx.indices(size) == (0, size, 1):
                    x_idx = None
                # the whole x into a slice of the buffer: through a view made once
                x_copy = (
                    e.buffer[e.x_pos] if x_idx is None and isinstance(e.x_pos, slice) else None,
                    e.x_pos,
                    x_idx,
                )
            forward = None
            if e.send is not None and e.forward:
                forward = tuple(
                    (
                        _view_pair(e.buffer, pos, source, out_pos) if plain else None,
                        source,
                        pos,
                        out_pos,
                        scale,
                        offset,
                        plain,
                    )
                    for source, pos, out_pos, scale, offset, plain in self._merged(e.buffer, e.forward)
                )
            signal = (e.signal_pos, e.signal_idx) if e.send is not None and e.signalled else None
            to_g = None
            if e.outputs is not None and e.to_g:
                to_g = (
                    _view_pair(self.g, e.g_pos, e.view, e.g_out) if e.g_plain else None,
                    e.g_pos,
                    e.g_out,
                    None if e.g_plain else e.g_scale,
                    e.g_offset,
                )
            plan.append(
                (
                    e.buffer if e.send is not None else None,
                    x_copy,
                    forward,
                    signal,
                    e.send,
                    e.timing,
                    e.inst.do_step,
                    e.outputs.read_into if e.outputs is not None else None,
                    e.view,
                    to_g,
                )
            )
        self._steps = tuple(plan)
        self._direct = self._direct_plan()
        # values_now copies a stage's outputs if all its connections are plain, else scales all of
        # them (1.0 * -0.0 + 0.0 is +0.0): g holds the same bits when its part is treated alike
        self._g_is_values = all(e.plain == e.g_plain for e in self._stages if e.to_g)

    def _direct_plan(self) -> tuple | None:
        """`_steps` for an advancing sweep at the buffer `x`, every copy a view pair made once:
        (copies, send, do_step, read_into, out, copies to g) per stage, in `run`'s order. None where a
        stage needs more than copies (input timing, signals, fancy indices, scaled connections)."""
        stages = []
        for buf, x_copy, forward, signal, send, timing, do_step, read_into, out, to_g in self._steps:
            if timing is not None or signal is not None:
                return None
            copies = []
            if x_copy is not None:
                _, x_pos, x_idx = x_copy
                pair = _view_pair(buf, x_pos, self.x, slice(None) if x_idx is None else x_idx)
                if pair is None:
                    return None
                copies.append(pair)
            for views, *_ in forward or ():
                if views is None:
                    return None
                copies.append(views)
            to_g_copies: tuple = ()
            if read_into is not None and to_g is not None:
                if to_g[0] is None:
                    return None
                to_g_copies = (to_g[0],)
            stages.append((tuple(copies), send, do_step, read_into, out, to_g_copies))
        return tuple(stages)

    def advance(self, t: float, h: float) -> bool:
        """`run(self.x, no signals, t, h, advance=True, check=False)` through the direct plan (the same
        copies in the same order, no branches on what a stage does not need); False: no direct plan
        (the caller runs `run`), nothing done."""
        direct = self._direct
        if direct is None:
            return False
        rollback = self.rollback
        for copies, send, do_step, read_into, out, to_g in direct:
            for target, source in copies:
                target[...] = source
            if send is not None:
                send()
            do_step(t, h, rollback)
            if read_into is not None:
                read_into(out)
                for target, source in to_g:
                    target[...] = source
        return True

    def _merged(self, buffer: np.ndarray, forward: list) -> list:
        """Plain forward copies from several sources as one gather from `read` (e.g. 20 coaches into
        the bridge: one numpy call instead of 20); scaled ones stay per source. The same values land."""
        plain = [entry for entry in forward if entry[5]]
        if len(plain) < 2:
            return forward
        base = self.read.ctypes.data
        to, at = [], []
        for source, pos, out_pos, _, _, _ in plain:
            offset = (source.ctypes.data - base) // self.read.itemsize  # the source view's place in `read`
            to.append(np.arange(len(buffer))[pos])
            at.append(offset + np.arange(len(source))[out_pos])
        gather = (self.read, as_index(np.concatenate(to)), as_index(np.concatenate(at)), None, None, True)
        return [gather] + [entry for entry in forward if not entry[5]]

    def run(
        self, x: np.ndarray, signals: np.ndarray, t: float, h: float, advance: bool, check: bool = True
    ) -> np.ndarray:
        """Evaluate the fixed-point map once at iterate `x`; returns G(x) (a buffer the next sweep reuses).

        Unless `check` is False (the compiled step checks `read` itself), a non-finite output raises
        NonFiniteOutputError and `read_list` is refreshed."""
        g = self.g
        rollback = self.rollback
        for buf, x_copy, forward, signal, send, timing, do_step, read_into, out, to_g in self._steps:
            if send is not None:
                if x_copy is not None:
                    x_view, x_pos, x_idx = x_copy
                    if x_view is not None:
                        x_view[...] = x
                    else:
                        buf[x_pos] = x if x_idx is None else x[x_idx]
                if forward is not None:
                    for views, source, pos, out_pos, scale, offset, plain in forward:
                        if views is not None:
                            views[0][...] = views[1]
                        elif plain:
                            buf[pos] = source[out_pos]
                        else:
                            buf[pos] = scale * source[out_pos] + offset
                if signal is not None:
                    buf[signal[0]] = signals[signal[1]]
                if timing is None or not advance:
                    send()
                else:
                    timing.before_step(buf, h)  # held step mean, or u(t) and its slope
            if advance:
                do_step(t, h, rollback)
                if timing is not None and send is not None:
                    send()  # u(t+h) at t+h: outputs with direct feedthrough see the end values
            if read_into is not None:
                read_into(out)
                if to_g is not None:
                    views, g_pos, g_out, g_scale, g_offset = to_g
                    if views is not None:
                        views[0][...] = views[1]
                    elif g_scale is None:
                        g[g_pos] = out[g_out]
                    else:
                        g[g_pos] = g_scale * out[g_out] + g_offset
        if not check:
            return g
        read = self.read  # one sum (NaN/inf propagate); the per-variable search only on failure
        if self._small_read:
            self.read_list = listed = read.tolist()  # also what the Eq. 21 pairs are measured on
            total = sum(listed)
        else:
            total = np.add.reduce(read)  # read.sum() without its Python wrapper
        if not math.isfinite(total):
            self._non_finite(t + h if advance else t)
        return g

    def values_now(self) -> np.ndarray:
        """Every connection's value from the outputs of the last sweep (`values`, filled here)."""
        c = self.values
        for e in self._stages:
            if e.plain:
                c[e.out_conn] = e.view[e.out_pos]
            elif e.mapped:
                c[e.out_conn] = e.scale * e.view[e.out_pos] + e.offset
        return c

    def accepted_iterate(self) -> np.ndarray:
        """The iterated connections' values after the last sweep: `values_now()[iterated]`, bit for bit.

        That is G(x) itself (the buffer `g`, valid until the next sweep) when every stage maps the
        outputs that feed it as `values_now` does, which is the usual case (unit scales, no offsets).
        """
        if self._g_is_values:
            return self.g
        return self.values_now()[self.iterated]

    def read_outputs(self) -> np.ndarray:
        """Read every instance's outputs (no inputs set) into the connection values (a copy)."""
        c = self.values
        for e in self._stages:
            if e.outputs is not None:
                out = e.view
                e.outputs.read_into(out)
                if e.mapped:
                    c[e.out_conn] = e.scale * out[e.out_pos] + e.offset
        if self._small_read:
            self.read_list = self.read.tolist()
        return c.copy()

    def accept_inputs(self) -> None:
        """The step is accepted: its end-of-step inputs start the next step of timed instances."""
        for e in self._timed:
            if e.timing is not None:
                e.timing.accept(e.buffer)

    def _non_finite(self, time: float) -> None:
        bad = np.flatnonzero(~np.isfinite(self.read))
        if not bad.size:
            return  # finite values whose sum overflowed
        name, variable = self._labels[bad[0]]
        value = float(self.read[bad[0]])
        others = f" (and {bad.size - 1} more output(s))" if bad.size > 1 else ""
        raise NonFiniteOutputError(
            f"instance {name!r} output {variable!r} is {value} at t={time:.9g} s{others}; the run stops "
            f"before the value reaches the results (an unstable or ill-conditioned model, or inputs "
            f"outside its range)",
            time=time,
            instance=name,
            variable=variable,
            value=value,
        )
