"""Figures and a table from finished runs: ``python -m trainers.report <folders> [--out docs]``.

Reads what the trainers wrote on disk (never wandb's servers): each run folder's
``summary.json``, ``.hydra/config.yaml``, ``.hydra/overrides.yaml``, the config-group choices in
``.hydra/hydra.yaml`` and the CSV scalars of
TorchRL's CSVLogger (``<run>/<run_name>/scalars/train/*.csv``). Folders may be runs or sweep
folders holding runs. It writes, in the paper's layout:

* ``fig3_training.png``: reward, coverage rate, min-steps, connection rate against episodes,
  one line per experiment with the band between its seeds (paper Fig. 3 a-d);
* ``fig4_test.png``: final-test coverage and connection rate per experiment (Fig. 4);
* ``learning_frames.png`` and ``learning_wall.png``: the evaluations' coverage rate, connection
  rate and min-steps during training against frames and against wall time, one line per group
  (MADDPG and MAPPO side by side when the folders hold both);
* on every curve, a dotted vertical at each run's time-to-quality (``summary.json``'s
  ``time_to_quality``: its first test with coverage and connection both >= 0.97);
* ``fig2_<key>.png``: final rates against any swept hyper-parameter (Fig. 2 a/b);
* ``report.md``: one row per run and one per group (mean over seeds).

A group is an experiment (``cca``, ``nca``) and the values of any swept hyper-parameter,
prefixed by the algorithm (``maddpg``, ``mappo``) when the runs hold several; seeds are pooled.
A hyper-parameter is swept when the runs' resolved values of an overridden key differ (a run
that spells a default as an override joins the runs that keep it).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from effcov.evaluation import METRIC_LABELS, SUMMARY_METRICS, format_interval
from effcov.files import write_text
from effcov.params import TaskParams
from trainers.plots import bar_chart, curves, sweep_chart

log = logging.getLogger(__name__)
CURVES = (
    ("return", "episode reward"),
    ("coverage_rate", "coverage rate"),
    ("min_steps", "min-steps"),
    ("connection_rate", "connection rate"),
)
EVAL_CURVES = (
    ("coverage_rate", "test coverage rate"),
    ("connection_rate", "test connection rate"),
    ("min_steps", "test min-steps"),
)
IGNORED_OVERRIDES = (
    "seed",
    "+experiment",
    "experiment_name",
    "logger",
    "progress",
    "threads",
    "resume",
    "+sweep",
)


def find_runs(folders: Sequence[str | Path]) -> list[Path]:
    """Every run folder (holding ``summary.json``) at or below ``folders``, sorted.

    Examples:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> for run in ("1_nca", "0_cca"):
        ...     write_text(root / "sweep" / run / "summary.json", "{}")
        >>> [p.name for p in find_runs([root])]
        ['0_cca', '1_nca']
    """
    runs = set()
    for folder in folders:
        folder = Path(folder)
        if (folder / "summary.json").is_file():
            runs.add(folder)
        runs.update(p.parent for p in folder.rglob("summary.json"))
    return sorted(runs)


def load_run(run: Path) -> dict:
    """A run's summary, config, overrides and training curves.

    Examples:
        >>> import tempfile
        >>> run = Path(tempfile.mkdtemp()) / "0_cca"
        >>> write_text(run / "summary.json", json.dumps({"experiment": "cca"}))
        >>> info = load_run(run)  # no .hydra folder, no CSV scalars
        >>> info["experiment"], info["algorithm"], info["overrides"], info["curves"]
        ('cca', 'maddpg', [], {})
    """
    summary = json.loads((run / "summary.json").read_text())
    config_file = run / ".hydra" / "config.yaml"
    config = yaml.safe_load(config_file.read_text()) if config_file.is_file() else {}
    overrides_file = run / ".hydra" / "overrides.yaml"
    overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
    hydra_file = run / ".hydra" / "hydra.yaml"
    hydra_cfg = yaml.safe_load(hydra_file.read_text()) if hydra_file.is_file() else {}
    choices = ((hydra_cfg or {}).get("hydra") or {}).get("runtime", {}).get("choices") or {}
    max_steps = (config.get("env") or {}).get("max_steps", TaskParams.max_steps)
    curves_ = {}
    for metric, _ in CURVES:
        for path in run.glob(f"*/scalars/train/{metric}.csv"):
            frames, values = _read_csv(path)
            curves_[metric] = (frames / max_steps, values)  # one episode per env per T frames
    by_frames, by_wall = {}, {}
    walls = list(run.glob("*/scalars/time/wall_s.csv"))
    for metric, _ in EVAL_CURVES:
        for path in run.glob(f"*/scalars/eval/{metric}.csv"):
            frames, values = _read_csv(path)
            by_frames[metric] = (frames, values)
            if walls:
                wall_frames, wall_s = _read_csv(walls[0])
                by_wall[metric] = (np.interp(frames, wall_frames, wall_s), values)
    return {
        "path": run,
        "summary": summary,
        "config": config,
        "overrides": overrides or [],
        "choices": choices,
        "curves": curves_,
        "eval_by_frames": by_frames,
        "eval_by_wall": by_wall,
        "experiment": summary.get("experiment", config.get("experiment_name", run.name)),
        "algorithm": summary.get("algorithm", "maddpg"),
        "max_steps": max_steps,
    }


def _quality_marks(by_experiment: dict, position) -> dict[str, list[float]]:
    """Each group's time-to-quality marks: ``position(time_to_quality, run)`` of each run
    that reached it."""
    return {
        group: [
            position(run["summary"]["time_to_quality"], run)
            for run in rs
            if run["summary"].get("time_to_quality")
        ]
        for group, rs in by_experiment.items()
    }


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with path.open() as f:
        rows = [(float(a), float(b)) for a, b in csv.reader(f) if a and b]
    data = np.array(rows, dtype=float).reshape(-1, 2)
    return data[:, 0], data[:, 1]


def swept_keys(runs: list[dict]) -> dict[str, list]:
    """Overridden keys (besides seed, experiment, ...) whose values (:func:`run_value`) differ
    across runs, with those values.

    Examples:
        >>> run = lambda g: {"overrides": [f"algo.gamma={g}", "seed=0"], "choices": {},
        ...                  "config": {}}
        >>> swept_keys([run(0.9), run(0.99)])  # seed is never a swept key
        {'algo.gamma': ['0.9', '0.99']}
    """
    keys = {
        item.partition("=")[0]
        for run in runs
        for item in run["overrides"]
        if item.partition("=")[0] not in IGNORED_OVERRIDES
    }
    values = {key: {run_value(run, key) or "default" for run in runs} for key in keys}
    return {k: sorted(values[k]) for k in sorted(values) if len(values[k]) > 1}


def run_value(run: dict, key: str) -> str | None:
    """A run's value of an override key: the option chosen for a config group (``algo``), else
    the entry of its saved config (defaults included), else its override; None without any.

    Examples:
        >>> run = {"overrides": ["algo=mappo"], "choices": {"algo": "mappo"}, "config": {"seed": 3}}
        >>> run_value(run, "algo"), run_value(run, "seed"), run_value(run, "algo.gamma")
        ('mappo', '3', None)
    """
    name = key.lstrip("+~")
    if name in run["choices"]:
        return str(run["choices"][name])
    node = run["config"]
    for part in name.split("."):
        if not isinstance(node, dict) or part not in node:
            node = None
            break
        node = node[part]
    if node is not None and not isinstance(node, dict | list):
        return str(node)
    for item in run["overrides"]:
        k, _, v = item.partition("=")
        if k == key:
            return v
    return None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def group_stats(runs: list[dict]) -> dict:
    """Per metric: mean over runs, and the lowest/highest of their 95% interval bounds (the
    metrics every run's summary holds).

    Examples:
        >>> stat = lambda m: {"mean": m, "ci_low": m - 0.25, "ci_high": m + 0.25}
        >>> run = lambda m: {"summary": {"coverage_rate": stat(m), "wall_time_s": 10.0,
        ...                              "frames": 100}}
        >>> group_stats([run(0.5), run(0.75)])
        {'coverage_rate': {'mean': 0.625, 'ci_low': 0.25, 'ci_high': 1.0}, 'wall_time_s': 10.0,
         'frames': 100, 'seeds': 2}
    """
    out = {}
    for key in _metrics(runs):
        stats = [r["summary"][key] for r in runs]
        out[key] = {
            "mean": float(np.mean([s["mean"] for s in stats])),
            "ci_low": float(min(s["ci_low"] for s in stats)),
            "ci_high": float(max(s["ci_high"] for s in stats)),
        }
    out["wall_time_s"] = float(np.mean([r["summary"]["wall_time_s"] for r in runs]))
    out["frames"] = int(np.mean([r["summary"]["frames"] for r in runs]))
    out["seeds"] = len(runs)
    return out


def report(folders: Sequence[str | Path], out: str | Path) -> dict:
    """Write the figures and ``report.md`` for the runs under ``folders`` into ``out``.

    Examples:
        >>> # python -m trainers.report <multirun folder> --out <folder> (after the runs finish)
    """
    runs = [load_run(p) for p in find_runs(folders)]
    if not runs:
        raise ValueError(f"no run (a folder with summary.json) under {list(map(str, folders))}.")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)  # only once there is something to write
    swept = swept_keys(runs)
    several_algorithms = len({run["algorithm"] for run in runs}) > 1
    by_experiment = defaultdict(list)  # one group per experiment and swept value (not seed)
    for run in runs:
        values = [f"{k}={run_value(run, k)}" for k in swept if run_value(run, k) is not None]
        name = [run["algorithm"]] if several_algorithms else []
        by_experiment[" ".join([*name, run["experiment"], *values])].append(run)
    groups = {name: group_stats(rs) for name, rs in by_experiment.items()}
    written = []
    series = {name: [r["curves"] for r in rs] for name, rs in by_experiment.items()}
    if any(r["curves"] for r in runs):
        marks = _quality_marks(by_experiment, lambda q, run: q["frames"] / run["max_steps"])
        curves(series, out / "fig3_training.png", CURVES, marks=marks)
        written.append("fig3_training.png")
    episodes = "/".join(map(str, sorted({r["summary"].get("episodes") for r in runs} - {None})))
    title = f"final test, {episodes} episodes a run" if episodes else "final test"
    bar_chart(groups, out / "fig4_test.png", title=title)
    written.append("fig4_test.png")
    for key, name, xlabel in (
        ("eval_by_frames", "learning_frames.png", "frames"),
        ("eval_by_wall", "learning_wall.png", "wall time (s)"),
    ):
        if any(r[key] for r in runs):
            series = {g: [r[key] for r in rs] for g, rs in by_experiment.items()}
            unit = "frames" if key == "eval_by_frames" else "seconds"
            marks = _quality_marks(by_experiment, lambda q, run, unit=unit: q[unit])
            curves(series, out / name, EVAL_CURVES, xlabel=xlabel, marks=marks)
            written.append(name)
    for key in swept:
        points = defaultdict(list)
        for run in runs:
            value = run_value(run, key)
            if value is None or not _is_number(value):
                continue
            for metric in ("coverage_rate", "connection_rate"):
                points[metric].append((float(value), run["summary"][metric]))
        if not points:  # not a numeric hyper-parameter: the groups' table and Fig. 4 show it
            continue
        for metric in points:
            points[metric].sort(key=lambda p: p[0])
        name = f"fig2_{key.replace('.', '_')}.png"
        sweep_chart(points, out / name, xlabel=key)
        written.append(name)
    write_text(out / "report.md", _markdown(runs, groups, written))
    return {"groups": groups, "figures": written, "runs": len(runs)}


def _metrics(runs: list[dict]) -> list[str]:
    """The :data:`SUMMARY_METRICS` that every run's summary holds (one that a run's
    summary.json lacks is left out)."""
    return [k for k in SUMMARY_METRICS if all(k in r["summary"] for r in runs)]


def _markdown(runs: list[dict], groups: dict, figures: list[str]) -> str:
    keys = _metrics(runs)
    labels = [METRIC_LABELS[k] for k in keys]
    headings = ["experiment", "seeds", *labels, "frames", "wall time (s)"]
    lines = ["| " + " | ".join(headings) + " |", "|---" * len(headings) + "|"]
    for name, g in groups.items():
        cells = [format_interval(g[k]) for k in keys]
        lines.append(
            f"| {name} | {g['seeds']} | " + " | ".join(cells) + f" | {g['frames']} | "
            f"{g['wall_time_s']:.0f} |"
        )
    lines += ["", "| run | overrides | coverage | connection | min-steps | wall time (s) |"]
    lines.append("|---|---|---|---|---|---|")
    for run in runs:
        s = run["summary"]
        lines.append(
            f"| {run['path'].name} | {' '.join(run['overrides'])} | "
            f"{s['coverage_rate']['mean']:.3f} | {s['connection_rate']['mean']:.3f} | "
            f"{s['min_steps']['mean']:.1f} | {s['wall_time_s']:.0f} |"
        )
    lines += ["", *[f"![{f}]({f})" for f in figures]]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> dict:
    """The command line: :func:`report` of ``folders`` into ``--out`` (by default the first
    folder's ``report/``).

    Examples:
        >>> # python -m trainers.report outputs/multirun/<date>/<time> --out docs/results
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="run or sweep folders")
    parser.add_argument("--out", default=None, help="where figures and report go (FOLDER/report)")
    args = parser.parse_args(argv)
    out = Path(args.folders[0]) / "report" if args.out is None else Path(args.out)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        result = report(args.folders, out)
    except ValueError as error:  # bad input: one line, not a traceback
        raise SystemExit(f"error: {error}") from None
    log.info("wrote %s to %s from %d runs", ", ".join(result["figures"]), out, result["runs"])
    return result


if __name__ == "__main__":
    main()
