"""Figures in the paper's layout (Fig. 2-4), drawn with matplotlib's Agg canvas to PNG."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from effcov.files import atomic_path


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight")


def bar_chart(results: Mapping[str, dict], path: Path, title: str = "") -> None:
    """Fig. 4: coverage and connection rate per policy, mean with its 95% interval.

    Examples:
        >>> import tempfile
        >>> rate = {"mean": 0.8, "ci_low": 0.7, "ci_high": 0.9}
        >>> path = Path(tempfile.mkdtemp()) / "fig4.png"
        >>> bar_chart({"team": {"coverage_rate": rate, "connection_rate": rate}}, path)
        >>> path.exists()
        True
    """
    labels = list(results)
    x = np.arange(len(labels))
    fig = Figure(figsize=(max(5.0, 1.3 * len(labels) + 2), 3.6))
    ax = fig.add_subplot()
    for offset, key, name in (
        (-0.2, "coverage_rate", "coverage"),
        (0.2, "connection_rate", "connection"),
    ):
        mean = np.array([results[k][key]["mean"] for k in labels])
        low = np.array([results[k][key]["ci_low"] for k in labels])
        high = np.array([results[k][key]["ci_high"] for k in labels])
        ax.bar(x + offset, mean, 0.4, yerr=[mean - low, high - mean], capsize=3, label=name)
    ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("rate (mean, 95% CI)")
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    _save(fig, path)


def curves(
    series: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]],
    path: Path,
    panels: Sequence[tuple[str, str]],
    xlabel: str = "episodes",
    marks: Mapping[str, Sequence[float]] | None = None,
) -> None:
    """Fig. 3: one panel per metric, one line per group with its min-max band over seeds.

    ``series[group]`` is a list (one per seed) of ``{metric: (x, y)}``-like mappings; the
    seeds are interpolated onto the first seed's x. ``marks[group]``: x positions (each seed's
    time-to-quality) drawn as dotted verticals in the group's colour.

    Examples:
        >>> import tempfile
        >>> x, path = np.arange(3.0), Path(tempfile.mkdtemp()) / "fig3.png"
        >>> curves({"cca": [{"coverage": (x, x / 2)}]}, path, [("coverage", "coverage rate")])
        >>> path.exists()
        True
    """
    fig = Figure(figsize=(4.0 * len(panels), 3.2))
    for i, (metric, ylabel) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        for group, runs in series.items():
            runs = [r[metric] for r in runs if metric in r]
            if not runs:
                continue
            x0 = runs[0][0]
            ys = np.stack([np.interp(x0, x, y) for x, y in runs])
            seeds = f"{len(runs)} seed{'s' if len(runs) > 1 else ''}"
            (line,) = ax.plot(x0, ys.mean(0), label=f"{group} ({seeds})")
            ax.fill_between(x0, ys.min(0), ys.max(0), alpha=0.25)
            for x in (marks or {}).get(group, ()):
                ax.axvline(x, color=line.get_color(), linestyle=":", linewidth=1)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"({chr(97 + i)}) {ylabel}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def sweep_chart(
    points: Mapping[str, Sequence[tuple[float, dict]]], path: Path, xlabel: str
) -> None:
    """Fig. 2: final coverage and connection rate against a swept hyper-parameter.

    Examples:
        >>> import tempfile
        >>> rate = {"mean": 0.8, "ci_low": 0.7, "ci_high": 0.9}
        >>> path = Path(tempfile.mkdtemp()) / "fig2.png"
        >>> sweep_chart({"coverage_rate": [(0.9, rate)], "connection_rate": [(0.9, rate)]},
        ...             path, xlabel="gamma")
        >>> path.exists()
        True
    """
    fig = Figure(figsize=(5.0, 3.4))
    ax = fig.add_subplot()
    for key, name in (("coverage_rate", "coverage rate"), ("connection_rate", "connection rate")):
        xs = [x for x, _ in points[key]]
        mean = np.array([s["mean"] for _, s in points[key]])
        low = np.array([s["ci_low"] for _, s in points[key]])
        high = np.array([s["ci_high"] for _, s in points[key]])
        ax.errorbar(xs, mean, yerr=[mean - low, high - mean], marker="o", capsize=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("final test rate")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    _save(fig, path)
