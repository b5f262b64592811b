"""Paired evaluation of learned policies and controllers: ``python -m trainers.evaluate``.

Examples::

    python -m trainers.evaluate policy=greedy
    python -m trainers.evaluate policy=greedy +safety=connectivity env.agent_init=connected
    python -m trainers.evaluate 'compare=[outputs/runs/.../policy.pt,team,greedy+connectivity]'

A policy is a controller name of :mod:`effcov.controllers` (``random``, ``greedy``,
``effective_coverage``, ``team``), optionally with the controller's own arguments as
``:key=value`` parts (``team:spread=0``, ``greedy:assignment=matching``; quote them on the
command line), or the path of a ``policy.pt`` written by a trainer; a ``+connectivity``
suffix (or ``+safety=connectivity`` for all) wraps it in the connectivity layer. Every
policy meets the same seeded layouts (``seed``), so episodes pair: the table reports each
metric's mean with a bootstrap 95% interval, and
:func:`torchrl.collectors.paired_comparison` of every policy against the first.

A trained policy keeps the observation, action mode and critic state it was trained with; the
task constants (and so the eq. (6) return reported) are this run's ``env``.
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.evaluation import (
    METRIC_LABELS,
    SUMMARY_METRICS,
    compare,
    evaluate_policy,
    format_interval,
    summarize,
)
from effcov.files import atomic_path, write_text
from effcov.metrics import METRICS
from effcov.params import make_params, policy_interface
from trainers.config import (
    CONF_DIR,
    EVALUATE_RULES,
    EvaluateConfig,
    check_known_keys,
    check_run,
    register_configs,
)
from trainers.entry import one_line_errors
from trainers.models import load_policy
from trainers.models.policy_file import read_policy_file
from trainers.plots import bar_chart

log = logging.getLogger(__name__)


register_configs()


def build_policy(
    spec: str,
    env_params: dict,
    safety: bool,
    device: str = "cpu",
    information: str | None = None,
):
    """The policy named by ``spec`` and the env parameters it runs on: a policy file's own
    interface (its observation, its ``information``), with ``information`` in place of the
    file's if given.

    Returns ``(policy, env_params)``: a controller or a loaded actor (wrapped in the
    connectivity layer if ``spec`` ends with ``+connectivity`` or ``safety``).

    Examples:
        >>> policy, params = build_policy("team:spread=0+connectivity", {"max_steps": 5}, False)
        >>> type(policy).__name__, params["max_steps"]
        ('TensorDictSequential', 5)
    """
    from effcov.controllers import CONTROLLERS, make_controller, with_connectivity

    name, suffix = split_spec(spec)
    if suffix not in ("", "connectivity"):
        raise ValueError(f"policy {spec!r}: the only suffix is '+connectivity'.")
    params = dict(env_params)
    if not name:
        raise ValueError(f"policy {spec!r}: name a controller or a policy file (.pt).")
    if Path(name).is_dir():
        raise ValueError(f"policy {name!r} is a folder: give its policy.pt ({name}/policy.pt).")
    if name.endswith(".pt") or Path(name).is_file() or "/" in name:
        if not Path(name).is_file():
            raise ValueError(f"policy file {name!r} does not exist.")
        payload = read_policy_file(name)
        interface = policy_interface(payload["env"])
        params.update(interface)
        if information is not None:
            params["information"] = information
        try:
            env = EffectiveCoverageEnv(n_envs=1, seed=0, device=device, **params)
        except ValueError as error:  # the task's own parameters were checked by evaluate()
            raise ValueError(
                f"policy {name} (trained on {interface}) does not run on this env: {error}"
            ) from None
        policy = load_policy(name, env)
        layer = payload["model"].get("safety")
        if layer is not None and not (suffix or safety):
            log.warning(
                "policy %s was trained behind the %s layer (+safety=%s) and runs here without "
                "it: %s+%s tests it as its run did.",
                name, layer, layer, name, layer,
            )  # fmt: skip
    elif name.partition(":")[0] not in CONTROLLERS:
        raise ValueError(
            f"policy {spec!r} is neither a policy file (.pt) nor a controller of "
            f"{sorted(CONTROLLERS)}."
        )
    else:
        policy = make_controller(name, make_params(**params))
    if suffix or safety:
        policy = with_connectivity(policy, make_params(**params))
    return policy.to(device), params


def evaluate(cfg: DictConfig, out_dir: Path) -> dict:
    """Evaluate ``cfg.compare`` (or ``[cfg.policy]``) and write the CSV, table, chart, GIFs.

    Examples:
        >>> import tempfile
        >>> cfg = OmegaConf.create(dict(env={"max_steps": 3}, policy="greedy", compare=[],
        ...     episodes=2, seed=0, device="cpu", gif_episodes=0, information=None, safety=None))
        >>> out_dir = Path(tempfile.mkdtemp())
        >>> list(evaluate(cfg, out_dir)["results"]), sorted(p.name for p in out_dir.iterdir())
        (['greedy'], ['bars.png', 'episodes.csv', 'results.json', 'results.md'])
    """
    check_known_keys(cfg, EvaluateConfig)
    check_run(cfg, EVALUATE_RULES)
    if cfg.get("threads"):
        torch.set_num_threads(cfg.threads)
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    specs = list(cfg.compare) or [cfg.policy]
    twice = sorted({spec for spec in specs if specs.count(spec) > 1})
    if twice:
        raise ValueError(f"compare={specs} lists {twice} more than once: one row a policy.")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    safety = cfg.safety is not None
    results, per_episode = {}, {}
    layers = ["+connectivity" if safety and not split_spec(spec)[1] else "" for spec in specs]
    for spec, label in zip(specs, _labels(specs, layers), strict=True):
        policy, params = build_policy(spec, env_params, safety, cfg.device, cfg.information)
        metrics, rollout = evaluate_policy(
            policy, params, episodes=cfg.episodes, seed=cfg.seed, device=cfg.device
        )
        per_episode[label] = metrics
        results[label] = summarize(metrics, seed=cfg.seed)
        if cfg.gif_episodes > 0:
            _draw(rollout, params, out_dir / "episodes", label, cfg.gif_episodes)
        log.info("%s: %s", label, _line(results[label]))
    labels = list(results)
    comparisons = {
        label: compare(per_episode[label], per_episode[labels[0]], seed=cfg.seed)
        for label in labels[1:]
    }
    _write_csv(out_dir / "episodes.csv", per_episode)
    write_text(out_dir / "results.md", markdown_table(results, comparisons, labels[0]))
    payload = {"results": results, "paired_vs_first": comparisons, "seed": cfg.seed}
    write_text(out_dir / "results.json", json.dumps(payload, indent=2) + "\n")
    bar_chart(results, out_dir / "bars.png")
    return payload


def _labels(specs: list[str], layers: list[str]) -> list[str]:
    """Each policy's row name: :func:`_label` plus its ``layers`` entry, a policy file named by
    as few of its folders as tell it apart from every other (runs of one folder name in
    several sweeps: ``sweep_a/0_cca`` and ``sweep_b/0_cca``); a ValueError where no number of
    folders does (one policy spelt two ways).

    Examples:
        >>> _labels(["a/0_cca/policy.pt", "b/0_cca/policy.pt", "team"], ["", "", ""])
        ['a/0_cca', 'b/0_cca', 'team']
    """
    depth = [len(Path(split_spec(spec)[0]).parts) for spec in specs]
    names = [_label(spec, 1) + layer for spec, layer in zip(specs, layers, strict=True)]
    for k, spec in enumerate(specs):
        parents = 1
        while any(names[k] == _label(other, parents) + layers[o]
                  for o, other in enumerate(specs) if o != k):  # fmt: skip
            if parents >= depth[k]:
                raise ValueError(f"compare: {spec!r} names the same policy as another entry.")
            parents += 1
            names[k] = _label(spec, parents) + layers[k]
    return names


def _label(spec: str, parents: int = 1) -> str:
    """A short name: a policy file is named by its run folder (``.../0_cca/policy.pt`` is
    ``0_cca``; with ``parents=2``, ``<sweep>/0_cca``)."""
    name, suffix = split_spec(spec)
    if name.endswith(".pt"):
        folders = Path(name).parent.parts[-parents:]
        name = "/".join(folders) or name
    return f"{name}+{suffix}" if suffix else name


def split_spec(spec: str) -> tuple[str, str]:
    """A policy's name and what follows its ``+`` (``connectivity``, or ``""``); a policy
    file's path keeps any ``+`` of its folders.

    Examples:
        >>> split_spec("team+connectivity"), split_spec("runs/0_cca+b/policy.pt")
        (('team', 'connectivity'), ('runs/0_cca+b/policy.pt', ''))
    """
    if spec.endswith("+connectivity"):
        return spec.removesuffix("+connectivity"), "connectivity"
    if spec.endswith(".pt") or Path(spec).is_file():
        return spec, ""
    name, _, suffix = spec.partition("+")
    return name, suffix


def markdown_table(results: dict, comparisons: dict, reference: str) -> str:
    """Mean [95% CI] per metric and policy, then the paired differences to ``reference``.

    Examples:
        >>> stat = {"mean": 1.0, "ci_low": 1.0, "ci_high": 1.0}
        >>> team = dict.fromkeys(SUMMARY_METRICS, stat) | {"completed_rate": 1.0,
        ...                                              "boundary_hit_rate": 0.0}
        >>> print(markdown_table({"team": team}, {}, "team").splitlines()[2])
        | team | 1.000 [1.000, 1.000] | ... | 1.00 | 0.00 |
    """
    labels = [METRIC_LABELS[k] for k in SUMMARY_METRICS]
    headings = ["policy", *labels, "completed", "boundary hits"]
    lines = ["| " + " | ".join(headings) + " |", "|---" * len(headings) + "|"]
    for label, r in results.items():
        cells = [format_interval(r[k]) for k in SUMMARY_METRICS]
        cells += [f"{r['completed_rate']:.2f}", f"{r['boundary_hit_rate']:.2f}"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if comparisons:
        lines += ["", f"Paired differences against `{reference}` (same episodes):", ""]
        lines += ["| policy | metric | difference [95% CI] | P(improvement) |", "|---|---|---|---|"]
        for label, comp in comparisons.items():
            for key, c in comp.items():
                diff = f"{c['difference']:+.3f} [{c['ci_low']:+.3f}, {c['ci_high']:+.3f}]"
                pi = c["probability_of_improvement"]
                lines.append(f"| {label} | {key} | {diff} | {pi:.2f} |")
    return "\n".join(lines) + "\n"


def _line(r: dict) -> str:
    return ", ".join(f"{k}={r[k]['mean']:.3f}" for k in SUMMARY_METRICS)


def _write_csv(path: Path, per_episode: dict) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["policy", "episode", *METRICS])
        for label, metrics in per_episode.items():
            columns = [metrics[k].float().tolist() for k in METRICS]
            for i, row in enumerate(zip(*columns, strict=True)):
                writer.writerow([label, i, *row])


def _draw(rollout, params: dict, folder: Path, label: str, episodes: int) -> None:
    from effcov.render import render_rollout, save_gif, save_png

    folder.mkdir(parents=True, exist_ok=True)
    safe = "".join(c if c.isalnum() or c in "-_+" else "_" for c in label)
    for i in range(episodes):
        frames = render_rollout(rollout, make_params(**params), env_index=i, every=2)
        save_gif(frames, folder / f"{safe}_ep{i}.gif")
        save_png(frames[-1], folder / f"{safe}_ep{i}.png")


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="evaluate")
@one_line_errors
def main(cfg: DictConfig) -> dict:
    """Hydra entry point: :func:`evaluate` into the run's output folder.

    Examples:
        >>> # python -m trainers.evaluate 'compare=[team,greedy+connectivity]' episodes=20
    """
    return evaluate(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
