"""One table from a sweep of evaluations: ``python -m trainers.eval_table <folders> [--out F]``.

Reads the folders that ``python -m trainers.evaluate`` wrote (one run, or the jobs of a
multirun such as ``-m env.n_agents=3,4,6 env.n_pois=10,20``): each holds ``results.json`` and
``.hydra/overrides.yaml``. Each folder and policy gives one row: the folder's ``env.*``
overrides that differ between the folders (the task it was tested on), the policy, then
coverage rate, connection rate and min-steps (mean and 95% bootstrap interval) and the share
of completed episodes. Rows are sorted by the overrides' values, numbers as numbers.

Examples:
    python -m trainers.evaluate -m "compare=[runs/a/policy.pt,team]" env.n_agents=4,6
    python -m trainers.eval_table outputs/multirun/evaluate --out zero_shot.md
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import yaml

from effcov.evaluation import format_interval
from effcov.files import write_text

COLUMNS = ("coverage_rate", "connection_rate", "min_steps")


def find_evaluations(folders: Sequence[str | Path]) -> list[Path]:
    """The evaluation folders (holding ``results.json``) in or under ``folders``.

    Examples:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> write_text(root / "0" / "results.json", "{}")
        >>> [p.name for p in find_evaluations([root])]
        ['0']
    """
    found = []
    for folder in map(Path, folders):
        if not folder.exists():
            raise FileNotFoundError(f"{folder}: no such folder.")
        found += sorted(p.parent for p in folder.rglob("results.json"))
    if not found:
        raise FileNotFoundError(f"no results.json (an evaluation's output) under {list(folders)}.")
    return found


def task_overrides(folder: Path) -> dict[str, str]:
    """The ``env.*`` overrides the evaluation in ``folder`` ran with, by key.

    Examples:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> write_text(folder / ".hydra" / "overrides.yaml", "- env.n_agents=6\\n- seed=1\\n")
        >>> task_overrides(folder)
        {'env.n_agents': '6'}
    """
    path = folder / ".hydra" / "overrides.yaml"
    items = yaml.safe_load(path.read_text()) if path.exists() else []
    pairs = (item.lstrip("+").split("=", 1) for item in items or [])
    return {k: v for k, v in pairs if k.startswith("env.")}


def _order(value: str) -> tuple:
    try:
        return (0, float(value), "")
    except ValueError:
        return (1, 0.0, value)


def eval_table(folders: Sequence[str | Path]) -> str:
    """The markdown table of every evaluation in ``folders`` (module docstring).

    Examples:
        >>> import json, pathlib, tempfile
        >>> run = pathlib.Path(tempfile.mkdtemp()) / "0"
        >>> (run / ".hydra").mkdir(parents=True)
        >>> _ = (run / ".hydra" / "overrides.yaml").write_text("- env.n_agents=6\\n")
        >>> stat = {"mean": 1.0, "ci_low": 1.0, "ci_high": 1.0}
        >>> result = {k: stat for k in COLUMNS} | {"completed_rate": 1.0}
        >>> _ = (run / "results.json").write_text(json.dumps({"results": {"team": result}}))
        >>> print(eval_table([run]).splitlines()[2])  # one evaluation: its overrides
        | 6 | team | 1.000 [1.000, 1.000] | 1.000 [1.000, 1.000] | 1.000 [1.000, 1.000] | 1.00 |
    """
    rows, keys = [], []
    for folder in find_evaluations(folders):
        overrides = task_overrides(folder)
        keys += [k for k in overrides if k not in keys]
        results = json.loads((folder / "results.json").read_text())["results"]
        rows += [(overrides, label, stats) for label, stats in results.items()]
    if len(rows) > 1:  # the overrides that tell the rows apart
        keys = [k for k in keys if len({r[0].get(k) for r in rows}) > 1]
    rows.sort(key=lambda r: tuple(_order(r[0].get(k, "")) for k in keys))
    header = [*keys, "policy", *COLUMNS, "completed"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for overrides, label, stats in rows:
        cells = [overrides.get(k, "") for k in keys] + [label]
        cells += [format_interval(stats[c]) for c in COLUMNS]
        cells.append(f"{stats['completed_rate']:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> str:
    """The command line: :func:`eval_table` of ``folders``, printed (and written to ``--out``).

    Examples:
        >>> # python -m trainers.eval_table outputs/multirun/evaluate --out zero_shot.md
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="evaluation folders or folders holding them")
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)
    table = eval_table(args.folders)
    if args.out:
        write_text(Path(args.out), table)
    print(table, end="")
    return table


if __name__ == "__main__":
    main()
