"""1D meshes of a multi-span beam: node coordinates, supports and the span of each element."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tables import read_table


@dataclass(frozen=True)
class Mesh:
    """Nodes along a continuous beam whose supports sit at the span ends (x = 0 … L_total)."""

    nodes: np.ndarray  # (n_nodes,) increasing x coordinates, first 0, last L_total
    span_lengths: np.ndarray  # (n_spans,)
    support_nodes: np.ndarray  # (n_spans + 1,) node index of every support
    element_span: np.ndarray  # (n_el,) span index of every element

    @property
    def n_elements(self) -> int:
        return len(self.nodes) - 1

    @property
    def element_lengths(self) -> np.ndarray:
        return np.diff(self.nodes)

    @property
    def supports(self) -> np.ndarray:
        """x of every support (span ends)."""
        return np.concatenate(([0.0], np.cumsum(self.span_lengths)))

    @property
    def length(self) -> float:
        return float(self.supports[-1])

    @property
    def midspans(self) -> np.ndarray:
        """x of the middle of every span."""
        supports = self.supports
        return 0.5 * (supports[:-1] + supports[1:])


def uniform_mesh(span_lengths, n_elements: int) -> Mesh:
    """Equal elements within each span; the `n_elements` are shared by length, an even number per
    span (so every mid-span is a node)."""
    spans = _check_spans(span_lengths)
    if n_elements % 2 or n_elements < 2 * len(spans):
        raise ValueError(
            f"n_elements must be even and at least 2 per span ({2 * len(spans)}), got {n_elements}"
        )
    pairs = _share_by_length(n_elements // 2, spans)
    supports = np.concatenate(([0.0], np.cumsum(spans)))
    pieces = [np.linspace(supports[s], supports[s + 1], 2 * pairs[s] + 1)[:-1] for s in range(len(spans))]
    nodes = np.concatenate(pieces + [supports[-1:]])
    return _mesh(nodes, spans)


def mesh_from_nodes(nodes, span_lengths) -> Mesh:
    """A user mesh: node coordinates that must include every support (matched to 1e-9 of the length)."""
    spans = _check_spans(span_lengths)
    nodes = np.asarray(nodes, dtype=float).ravel()
    supports = np.concatenate(([0.0], np.cumsum(spans)))
    tol = 1e-9 * supports[-1]
    if len(nodes) < 2 or np.any(np.diff(nodes) <= 0):
        raise ValueError("mesh nodes must be strictly increasing")
    if abs(nodes[0]) > tol or abs(nodes[-1] - supports[-1]) > tol:
        raise ValueError(f"mesh nodes must run from 0 to the bridge length {supports[-1]} m")
    nodes = nodes.copy()
    for x in supports:
        hit = np.flatnonzero(np.abs(nodes - x) <= tol)
        if len(hit) != 1:
            raise ValueError(f"mesh nodes must contain the support at x = {x} m")
        nodes[hit[0]] = x
    return _mesh(nodes, spans)


def read_mesh(path, span_lengths) -> Mesh:
    """A user mesh from a CSV file holding one node x-coordinate per line."""
    return mesh_from_nodes(read_table(path, 1, "mesh_file")[:, 0], span_lengths)


def _mesh(nodes: np.ndarray, spans: np.ndarray) -> Mesh:
    supports = np.concatenate(([0.0], np.cumsum(spans)))
    support_nodes = np.searchsorted(nodes, supports)
    centres = 0.5 * (nodes[:-1] + nodes[1:])
    element_span = np.searchsorted(supports[1:-1], centres)
    return Mesh(nodes, spans, support_nodes, element_span)


def _check_spans(span_lengths) -> np.ndarray:
    spans = np.asarray(span_lengths, dtype=float).ravel()
    if len(spans) < 1 or np.any(~np.isfinite(spans)) or np.any(spans <= 0):
        raise ValueError(f"span lengths must be positive, got {spans.tolist()}")
    return spans


def _share_by_length(total: int, spans: np.ndarray) -> np.ndarray:
    """Split `total` units over the spans proportionally to length (largest remainder), at least one each."""
    share = total * spans / spans.sum()
    counts = np.maximum(1, np.floor(share).astype(int))
    while counts.sum() > total:
        counts[np.argmax(np.where(counts > 1, counts - share, -np.inf))] -= 1
    while counts.sum() < total:
        counts[np.argmax(share - counts)] += 1
    return counts
