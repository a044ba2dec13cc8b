"""Plots an engineer reads: the response against the vehicle's position with the axles' entry and
exit marked, the track profile the bridge FMU used, and scales that a case of a much larger
magnitude (a moving mass at ±1e4 m/s²) cannot flatten.

Everything comes from a run's stored files (`scenario.resolved.json` beside `results.csv`), so
`cosim plot DIR` draws the same figures as `cosim run`.
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

# a case whose peak exceeds this multiple of the median peak of the others gets its own panel:
# 20x leaves ordinary comparisons (speeds, damping: within a few times) on one axis
OWN_SCALE_RATIO = 20.0
RESOLVED = "scenario.resolved.json"


def scale_groups(results: Sequence, column: str, ratio: float = OWN_SCALE_RATIO) -> list[list]:
    """The results that have `column`, split so that none dwarfs the others on a shared axis.

    The first group holds the ordinary cases; each case whose max |.| exceeds `ratio` times the
    median max |.| of the ordinary ones follows in a group of its own.
    """
    having = [r for r in results if column in r]
    if len(having) < 2:
        return [having] if having else []
    peaks = {id(r): float(np.nanmax(np.abs(r[column]))) if len(r[column]) else 0.0 for r in having}
    ordered = sorted(having, key=lambda r: peaks[id(r)])
    normal, outliers = [ordered[0]], []
    for r in ordered[1:]:
        reference = float(np.median([peaks[id(n)] for n in normal]))
        if reference > 0.0 and peaks[id(r)] > ratio * reference:
            outliers.append(r)
        else:
            normal.append(r)
    keep = [r for r in having if r in normal]  # the caller's order in each group
    return [keep, *([r] for r in having if r in outliers)]


def resolved(result) -> dict[str, Any] | None:
    """The resolved scenario written beside a result's files (None for an in-memory run)."""
    folder = getattr(result, "output_dir", None)
    if folder is None or not (Path(folder) / RESOLVED).is_file():
        return None
    return json.loads((Path(folder) / RESOLVED).read_text())


def bridge_length(doc: dict[str, Any]) -> float:
    bridge = doc["bridge"]
    if "length" in bridge:
        return float(bridge["length"])
    return float(sum(bridge["parameters"]["span_length"]))


def supports(doc: dict[str, Any]) -> list[float]:
    spans = doc["bridge"].get("parameters", {}).get("span_length")
    if isinstance(spans, list) and "length" not in doc["bridge"]:
        return [0.0, *np.cumsum(spans).tolist()]
    return [0.0, bridge_length(doc)]


def front_axle_position(doc: dict[str, Any], time: np.ndarray) -> np.ndarray:
    """x of the first vehicle's front axle at each time (the plots' abscissa)."""
    from cosim.scenario.kinematics import constant_acceleration, profile_kinematics

    v = doc["vehicle"][0]
    offsets = v["axle_offsets"]
    start, t0 = v["front_axle_start"] - offsets[0], doc["simulation"].get("start_time", 0.0)
    if v.get("speed_profile"):  # a multibody vehicle's
        kin = profile_kinematics(start, offsets, v["speed"], v["speed_profile"], t0)
    else:
        kin = constant_acceleration(start, offsets, v["speed"], v.get("acceleration", 0.0), t0)
    return kin.positions_at(np.asarray(time, dtype=float))[:, 0]


def axle_marks(doc: dict[str, Any]) -> list[tuple[float, str]]:
    """Front-axle positions at which the first axle enters / leaves and the last axle enters / leaves.

    The last axle is that of the last vehicle when all vehicles keep one speed (a train), else the
    first vehicle's.
    """
    length = bridge_length(doc)
    vehicles = doc["vehicle"]
    first = vehicles[0]
    lead = first["front_axle_start"]
    same = all(
        v["speed"] == first["speed"] and v.get("acceleration", 0.0) == 0.0 == first.get("acceleration", 0.0)
        for v in vehicles
    )
    last = vehicles[-1] if same else first
    rear = last["front_axle_start"] - (last["axle_offsets"][0] - last["axle_offsets"][-1])
    spread = lead - rear  # front axle ahead of the last axle, m
    marks = [(0.0, "first axle on"), (length, "first axle off")]
    if spread > 0.0:
        marks += [(spread, "last axle on"), (length + spread, "last axle off")]
    return marks


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _label(r) -> str:
    return r.label or r.name or ""


def position_figure(
    results: Sequence, columns: Sequence[tuple[str, str]], title: str, path: Path
) -> Path | None:
    """Panels of `columns` against the first vehicle's front-axle position, axle entry/exit marked."""
    docs: list[tuple[Any, dict[str, Any]]] = []
    for r in results:
        d = resolved(r)
        if d is not None and d.get("vehicle"):
            docs.append((r, d))
    if not docs:
        return None
    usable = [r for r, _ in docs]
    x_of = {id(r): front_axle_position(d, r.time) for r, d in docs}
    panels = []
    for col, label in columns:
        if not any(col in r and np.any(r[col] != 0.0) for r in usable):
            continue
        for j, group in enumerate(scale_groups(usable, col)):
            panels.append((col, label if j == 0 else f"{label}\n(own scale)", group))
    if not panels:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(7.0, 2.4 * len(panels) + 0.8), sharex=True, squeeze=False
    )
    marks = axle_marks(docs[0][1])
    for ax, (col, label, group) in zip(axes[:, 0], panels):
        for r in group:
            ax.plot(x_of[id(r)], r[col], lw=1.0, label=_label(r))
        for x, text in marks:
            ax.axvline(x, color="0.35", lw=0.7, ls="--" if "last" in text else "-")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        if len(results) > 1:
            ax.legend(fontsize=7, loc="upper right")
    top = axes[0, 0]
    for x, text in marks:
        top.annotate(
            text,
            (x, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, 2),
            textcoords="offset points",
            fontsize=7,
            rotation=90,
            va="bottom",
            ha="left",
        )
    axes[-1, 0].set_xlabel("front axle position x (m; bridge from 0 to L)")
    fig.suptitle("\n".join(textwrap.wrap(title, 90)), fontsize=9, y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def track_profile(doc: dict[str, Any]):
    """(x, r(x), k_b(x) or None) of the builtin bridge's track, from the FMU parameters it was given.

    Built by the bridge FMU's own physics core (`vbi_fmus.bridge.vbi_bridge`) from the parameters in
    the resolved scenario, so the curve is the profile the FMU used, random profiles included.
    """
    if doc["bridge"].get("fmu") != "builtin:bridge":
        return None
    params = doc.get("resolved", {}).get("parameters", {}).get("bridge")
    if not params:
        return None
    from vbi_fmus.bridge.vbi_bridge.parameters import PARAMETER_FIELDS, BridgeParameters

    values: dict[str, Any] = {}
    for f in PARAMETER_FIELDS:
        if f.name in params:
            values[f.name] = params[f.name]
        elif f"{f.name}[0]" in params:
            default = list(getattr(BridgeParameters, f.name, f.default))
            for i in range(len(default)):
                default[i] = params.get(f"{f.name}[{i}]", default[i])
            values[f.name] = tuple(default)
    p = BridgeParameters(**values)
    if p.irregularity == "none" and p.ballast == "rigid":
        return None
    track = p.build().track
    length = sum(p.span_length[: p.n_spans])
    x = np.linspace(-p.approach_length, length + p.exit_length, 4001)
    r = np.asarray(track.irregularity.value(x), dtype=float) * np.ones_like(x)
    compliance = np.asarray(track.compliance.value(x), dtype=float) * np.ones_like(x)
    kb = (
        None
        if p.ballast == "rigid"
        else np.where(compliance > 0, 1.0 / np.where(compliance > 0, compliance, 1), np.inf)
    )
    return x, r, kb


DETAIL_LENGTH = 10.0  # m of bridge shown in the detail panel (a few wavelengths of a short-wave profile)


def track_figure(results: Sequence, title: str, path: Path) -> Path | None:
    """The surface irregularity r(x) along the whole track, a detail on the bridge, and k_b(x)."""
    drawn = []
    for r in results:
        doc = resolved(r)
        if doc is None:
            continue
        profile = track_profile(doc)
        if profile is not None:
            drawn.append((r, doc, profile))
    if not drawn:
        return None
    profiles: dict[bytes, list] = {}  # distinct r(x) -> the cases using it
    ballasts: dict[bytes, list] = {}
    rigid = []
    for r, _doc, (x, rx, kb) in drawn:
        profiles.setdefault(rx.tobytes(), [x, rx, []])[2].append(_label(r))
        if kb is None:
            rigid.append(_label(r))
        else:
            ballasts.setdefault(kb.tobytes(), [x, kb, []])[2].append(_label(r))
    several = len(results) > 1
    plt = _pyplot()
    rows = 2 + bool(ballasts)
    fig, axes = plt.subplots(rows, 1, figsize=(7.0, 2.3 * rows + 0.8), squeeze=False)
    length = bridge_length(drawn[0][1])
    detail = min(length, DETAIL_LENGTH)
    for x, rx, names in profiles.values():
        label = ", ".join(names) if several and len(profiles) > 1 else None
        axes[0, 0].plot(x, rx * 1e3, lw=0.6, label=label)
        inside = (x >= 0.0) & (x <= detail)
        axes[1, 0].plot(x[inside], rx[inside] * 1e3, lw=1.0, label=label)
    if ballasts:
        ax = axes[2, 0]
        for x, kb, names in ballasts.values():
            ax.plot(x, kb / 1e6, lw=1.0, label=", ".join(names) if several else None)
        ax.set_ylabel("ballast k_b (MN/m)")
        ax.set_xlabel("x (m)")
        if rigid:
            ax.text(0.01, 0.04, "rigid (no ballast): " + ", ".join(rigid), transform=ax.transAxes, fontsize=7)
        if several:
            ax.legend(fontsize=7)
    for k, ax in enumerate(axes[:, 0]):
        for xs in supports(drawn[0][1]):
            if k != 1 or xs <= detail:
                ax.axvline(xs, color="0.35", lw=0.7)
        if k != 1:
            ax.axvspan(0.0, length, color="0.9", zorder=0)
        ax.grid(True, lw=0.3)
    axes[0, 0].set_ylabel("irregularity r\n(mm, up +)")
    axes[0, 0].set_xlabel("x (m; bridge shaded, supports marked)")
    axes[1, 0].set_ylabel(f"r on the first\n{detail:g} m of the bridge (mm)")
    axes[1, 0].set_xlabel("x (m)")
    if several and len(profiles) > 1:
        axes[0, 0].legend(fontsize=7)
    fig.suptitle("\n".join(textwrap.wrap(f"{title} — track profile used".strip(" —"), 90)), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def span_figures(spans, panels, figure: Callable[[int, list[tuple[str, str]]], Path | None]) -> list[Path]:
    """`figure(s, columns)` for each span s, columns the mid-span `panels` (quantity, label) of span s;
    returns the files written (a figure with nothing to draw returns None)."""
    written = []
    for s in spans:
        path = figure(s, [(f"bridge.{q}[{s}]", label) for q, label in panels])
        if path:
            written.append(path)
    return written


def write_engineering_plots(results: Sequence, folder: Path, title: str, bridge_panels, spans) -> list[Path]:
    """The position plots per span and the track profile; returns the files written."""
    written = span_figures(
        spans,
        bridge_panels,
        lambda s, cols: position_figure(
            results,
            cols,
            f"{title} — span {s + 1} mid-span against position".strip(" —"),
            folder / f"bridge_midspan_span{s}_position.png",
        ),
    )
    path = track_figure(results, title, folder / "track_profile.png")
    if path:
        written.append(path)
    return written
