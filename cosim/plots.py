"""PNG plots like the paper's Figs. 4–7, with several cases overlaid (matplotlib, Agg backend)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

BRIDGE_PANELS = (
    ("midspan_displacement", "mid-span displacement (m, up +)"),
    ("midspan_acceleration", "mid-span acceleration (m/s²)"),
)
VEHICLE_PANELS = (
    ("body_z", "body displacement (m, up +)"),
    ("body_pitch", "pitch (rad, nose down +)"),
    ("body_zddot", "body acceleration (m/s²)"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _figure(results: Sequence, columns: Sequence[tuple[str, str]], title: str, path: Path) -> Path | None:
    """One column of panels against time; one line per result that has the column."""
    # a panel whose series is zero in every result (the pitch of a one-axle vehicle) is left out
    from cosim.plots_engineering import scale_groups

    # a case that dwarfs the others (a moving mass at ±1e4 m/s²) gets a panel of its own
    panels = [
        (col, label if j == 0 else f"{label}\n(own scale)", group)
        for col, label in columns
        if any(col in r and np.any(r[col] != 0.0) for r in results)
        for j, group in enumerate(scale_groups(results, col))
    ]
    if not panels:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(7.0, 2.4 * len(panels) + 0.6), sharex=True, squeeze=False
    )
    for ax, (col, label, group) in zip(axes[:, 0], panels):
        for r in group:
            ax.plot(r.time, r[col], lw=1.0, label=r.label or r.name or "")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        if len(results) > 1 and (ax is axes[0, 0] or len(group) < len(results)):
            ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("\n".join(textwrap.wrap(title, 90)), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_plots(results: Sequence, folder: str | Path, title: str = "") -> list[Path]:
    """Mid-span plots per span (Figs. 4, 6) and body plots per vehicle (Figs. 5, 7); returns the files."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = {n for r in results for n in r.series}
    spans = sorted(
        {
            int(n.rsplit("[", 1)[1].rstrip("]"))
            for n in names
            if n.startswith("bridge.midspan_") and n.endswith("]")
        }
    )
    from cosim.plots_engineering import span_figures, write_engineering_plots

    written = span_figures(
        spans,
        BRIDGE_PANELS,
        lambda s, cols: _figure(
            results,
            cols,
            f"{title} — span {s + 1} mid-span".strip(" —"),
            folder / f"bridge_midspan_span{s}.png",
        ),
    )
    vehicles = sorted({n.split(".", 1)[0] for n in names if n.split(".", 1)[1] in dict(VEHICLE_PANELS)})
    for v in vehicles:
        cols = [(f"{v}.{q}", label) for q, label in VEHICLE_PANELS]
        path = _figure(results, cols, f"{title} — vehicle {v}".strip(" —"), folder / f"vehicle_{v}.png")
        if path:
            written.append(path)
    for v in sorted({n.split(".", 1)[0] for n in names if ".force[" in n}):
        path = _contact_figure(
            results, v, f"{title} — contact forces {v}".strip(" —"), folder / f"contact_{v}.png"
        )
        if path:
            written.append(path)
    written += write_engineering_plots(results, folder, title, BRIDGE_PANELS, spans)
    return written


def _contact_figure(results: Sequence, vehicle: str, title: str, path: Path) -> Path | None:
    """Contact force of every wheel of a vehicle against time, with its static load Q (dashed)."""
    axles = sorted(
        {
            int(n.rsplit("[", 1)[1].rstrip("]"))
            for r in results
            for n in r.series
            if n.startswith(f"{vehicle}.force[")
        }
    )
    if not axles:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(axles), 1, figsize=(7.0, 1.9 * len(axles) + 0.8), sharex=True, squeeze=False)
    for ax, i in zip(axes[:, 0], axles):
        col = f"{vehicle}.force[{i}]"
        for r in results:
            if col not in r:
                continue
            (line,) = ax.plot(r.time, r[col], lw=1.0, label=r.label or r.name or "")
            wheel = next(
                (
                    w
                    for w in r.summary.get("contact", {}).get("wheels", [])
                    if w["vehicle"] == vehicle and w["axle"] == i
                ),
                None,
            )
            if wheel and wheel.get("static_load") is not None:
                ax.axhline(wheel["static_load"], color=line.get_color(), ls="--", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"F axle {i} (N)")
        ax.grid(True, lw=0.3)
    axes[-1, 0].set_xlabel("time (s)   dashed: static wheel load Q")
    if len(results) > 1:
        axes[0, 0].legend(fontsize=8)
    fig.suptitle("\n".join(textwrap.wrap(title, 90)), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
