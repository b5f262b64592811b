"""The evaluation and report commands, and every sweep/launcher config, on tiny budgets."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type

from effcov.evaluation import SUMMARY_METRICS, compare, evaluate_policy, summarize
from tests.tiny_runs import CONF_DIR, TINY_EVAL, compose_cfg
from trainers.evaluate import build_policy, evaluate
from trainers.report import load_run, report


def test_same_seed_gives_every_policy_the_same_layouts():
    from effcov.controllers import make_controller
    from effcov.params import make_params

    params = {"max_steps": 5}
    _, a = evaluate_policy(None, params, episodes=4, seed=7)
    _, b = evaluate_policy(
        make_controller("greedy", make_params(**params)), params, episodes=4, seed=7
    )
    for key in (("agents", "position"), ("pois", "position")):
        assert torch.equal(a[:, 0][key], b[:, 0][key])
    assert not torch.equal(a["agents", "action"], b["agents", "action"])
    _, c = evaluate_policy(None, params, episodes=4, seed=8)
    assert not torch.equal(a[:, 0]["pois", "position"], c[:, 0]["pois", "position"])


def test_paired_comparison_counts_fewer_min_steps_as_the_improvement():
    from tensordict import TensorDict

    def episodes(min_steps, coverage):
        n = len(min_steps)
        return TensorDict(
            {
                "min_steps": torch.tensor(min_steps, dtype=torch.float32),
                "coverage_rate": torch.tensor(coverage),
                "connection_rate": torch.ones(n),
                "components": torch.ones(n),
                "return": torch.zeros(n),
                "join_steps": torch.tensor(min_steps) / 10,  # fewer is better, as min-steps
                "split_steps": torch.tensor(coverage) * 2,  # more coverage here, more split
            },
            batch_size=[n],
        )

    # first: fewer steps in episodes 0 and 1, a tie in 2, more steps in 3; covers more in all
    first = episodes([40, 50, 60, 90], [1.0, 1.0, 1.0, 1.0])
    second = episodes([45, 55, 60, 80], [0.5, 0.5, 0.5, 0.5])
    out = compare(first, second)
    assert out["min_steps"]["difference"] == pytest.approx((-5 - 5 + 0 + 10) / 4)
    assert out["min_steps"]["probability_of_improvement"] == pytest.approx((2 + 0.5) / 4)
    assert out["coverage_rate"]["probability_of_improvement"] == 1.0
    assert out["connection_rate"]["probability_of_improvement"] == 0.5  # all ties
    assert out["join_steps"]["probability_of_improvement"] == pytest.approx((2 + 0.5) / 4)
    assert out["split_steps"]["probability_of_improvement"] == 0.0  # first splits more in all


def test_evaluate_compares_policies_and_writes_every_file(tmp_path):
    cfg = compose_cfg("evaluate", *TINY_EVAL, "compare=[greedy,random,greedy+connectivity]")
    payload = evaluate(cfg, tmp_path)
    assert list(payload["results"]) == ["greedy", "random", "greedy+connectivity"]
    assert set(payload["paired_vs_first"]) == {"random", "greedy+connectivity"}
    with (tmp_path / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 6
    greedy_cov = [float(r["coverage_rate"]) for r in rows if r["policy"] == "greedy"]
    assert payload["results"]["greedy"]["coverage_rate"]["mean"] == pytest.approx(
        sum(greedy_cov) / 6, abs=1e-6
    )
    table = (tmp_path / "results.md").read_text()
    assert "| greedy+connectivity |" in table and "Paired differences" in table
    for name in ("bars.png", "results.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert list((tmp_path / "episodes").glob("*.gif"))


def test_safety_group_wraps_every_policy(tmp_path):
    cfg = compose_cfg(
        "evaluate", *TINY_EVAL, "policy=greedy", "+safety=connectivity", "env.agent_init=connected"
    )
    payload = evaluate(cfg, tmp_path)
    (label,) = payload["results"]
    assert label == "greedy+connectivity"
    assert payload["results"][label]["connection_rate"]["mean"] == 1.0


def test_unknown_policy_fails_with_its_name(tmp_path):
    cfg = compose_cfg("evaluate", *TINY_EVAL, "policy=teleport")
    with pytest.raises((ValueError, KeyError), match="teleport"):
        evaluate(cfg, tmp_path)


@pytest.mark.parametrize(
    "override,message",
    [
        ("device=gpu", "device='gpu' is not a device"),
        ("device=cuda:99", "device='cuda:99' is not on this machine"),
        ("episodes=0", "episodes=0 is not allowed: it must be an integer >= 1"),
        ("seed=-1", "seed=-1 is not allowed: it must be an integer in [0, 2^63)"),
        ("compare=[greedy,team,greedy]", "lists ['greedy'] more than once: one row a policy"),
        ("gif_episodes=-1", "gif_episodes=-1 is not allowed: it must be an integer >= 0"),
        ("+episode=3", "episode is not a setting (misspelt?"),
        ("threads=-1", "threads=-1 is not allowed: it must be an integer >= 0"),
        (
            "episodes=2 gif_episodes=3",
            "gif_episodes=3 is not allowed: it must be at most episodes=2",
        ),
    ],
)
def test_a_bad_setting_fails_naming_it_before_writing(tmp_path, override, message):
    cfg = compose_cfg("evaluate", *TINY_EVAL, "policy=greedy", *override.split())
    with pytest.raises(ValueError, match=re.escape(message)):
        evaluate(cfg, tmp_path / "eval")
    assert not (tmp_path / "eval").exists()


def test_controller_arguments_in_a_policy_spec_reach_the_controller():
    from effcov.controllers import TeamController

    policy, _ = build_policy("team:spread=0", {"max_steps": 5}, safety=False)
    assert isinstance(policy, TeamController) and policy.spread == 0
    policy, _ = build_policy("greedy:assignment=matching+connectivity", {}, safety=False)
    assert policy[0].assignment == "matching"
    with pytest.raises(ValueError, match="'spread' is not an argument key=value"):
        build_policy("team:spread", {}, safety=False)
    with pytest.raises(ValueError, match="sprad"):
        build_policy("team:sprad=1", {}, safety=False)


def _fake_run(
    folder: Path,
    experiment: str,
    seed: int,
    coverage: float,
    extra=(),
    algorithm="maddpg",
    config="",
    choices="",
    metrics=SUMMARY_METRICS,
) -> None:
    (folder / ".hydra").mkdir(parents=True)
    overrides = [f"+experiment={experiment}", f"seed={seed}", *extra]
    (folder / ".hydra" / "overrides.yaml").write_text("\n".join(f"- {o}" for o in overrides))
    (folder / ".hydra" / "config.yaml").write_text("env:\n  max_steps: 10\n" + config)
    if choices:
        (folder / ".hydra" / "hydra.yaml").write_text(
            f"hydra:\n  runtime:\n    choices:\n{choices}"
        )
    stat = {"mean": coverage, "ci_low": coverage - 0.1, "ci_high": coverage + 0.1}
    summary = {k: stat for k in metrics}
    summary.update(experiment=experiment, frames=100, wall_time_s=3.0, algorithm=algorithm)
    (folder / "summary.json").write_text(json.dumps(summary))
    scalars = folder / experiment / "scalars" / "train"
    scalars.mkdir(parents=True)
    for metric in ("return", "coverage_rate", "min_steps", "connection_rate"):
        rows = "\n".join(f"{10 * (i + 1)},{coverage * i}" for i in range(5))
        (scalars / f"{metric}.csv").write_text(rows + "\n")
    evals = ("coverage_rate", "connection_rate", "min_steps")
    for group, metrics in (("eval", evals), ("time", ("wall_s",))):
        (folder / experiment / "scalars" / group).mkdir()
        for metric in metrics:
            rows = "\n".join(f"{100 * (i + 1)},{coverage * i}" for i in range(3))
            (folder / experiment / "scalars" / group / f"{metric}.csv").write_text(rows + "\n")


def test_report_draws_figures_and_tables_matching_its_inputs(tmp_path):
    for seed, cov in ((0, 0.4), (1, 0.6)):
        _fake_run(tmp_path / "sweep" / f"cca{seed}", "cca", seed, cov, ["algo.gamma=0.9"])
    _fake_run(tmp_path / "sweep" / "nca0", "nca", 0, 0.9, ["algo.gamma=0.99"])
    result = report([tmp_path / "sweep"], tmp_path / "out")
    assert result["runs"] == 3
    cca = result["groups"]["cca algo.gamma=0.9"]  # seeds pooled, swept value kept
    assert cca["coverage_rate"]["mean"] == pytest.approx(0.5)
    assert cca["coverage_rate"]["ci_low"] == pytest.approx(0.3)
    for name in ("fig3_training.png", "fig4_test.png", "fig2_algo_gamma.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
    table = (tmp_path / "out" / "report.md").read_text()
    assert "| cca algo.gamma=0.9 | 2 | 0.500 [0.300, 0.700]" in table


def test_report_leaves_out_a_metric_that_a_runs_summary_lacks(tmp_path):
    _fake_run(tmp_path / "a", "cca", 0, 0.4)
    _fake_run(tmp_path / "b", "cca", 1, 0.6, metrics=SUMMARY_METRICS[:-2])  # no join/split
    result = report([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    assert "join_steps" not in result["groups"]["cca"]
    assert result["groups"]["cca"]["return"]["mean"] == pytest.approx(0.5)
    header = (tmp_path / "out" / "report.md").read_text().splitlines()[0]
    assert "| return | frames |" in header and "join steps" not in header


def test_report_keeps_algorithms_apart(tmp_path):
    _fake_run(tmp_path / "a", "cca", 0, 0.2, algorithm="maddpg")
    _fake_run(tmp_path / "b", "cca", 0, 0.8, algorithm="mappo")
    result = report([tmp_path], tmp_path / "out")
    groups = result["groups"]
    assert groups["maddpg cca"]["coverage_rate"]["mean"] == pytest.approx(0.2)
    assert groups["mappo cca"]["coverage_rate"]["mean"] == pytest.approx(0.8)
    # both algorithms' test curves on one plot, against frames and against wall time
    assert {"learning_frames.png", "learning_wall.png"} <= set(result["figures"])
    run = load_run(tmp_path / "b")
    frames, coverage = run["eval_by_frames"]["coverage_rate"]
    wall, same = run["eval_by_wall"]["coverage_rate"]
    assert frames.tolist() == [100, 200, 300] and coverage.tolist() == pytest.approx([0, 0.8, 1.6])
    assert wall.tolist() == pytest.approx([0.0, 0.8, 1.6]) and same.tolist() == coverage.tolist()
    assert run["eval_by_frames"]["min_steps"][0].tolist() == [100, 200, 300]  # its third panel


def test_report_without_runs_says_so(tmp_path):
    with pytest.raises(ValueError, match="no run"):
        report([tmp_path], tmp_path / "out")


@pytest.mark.parametrize("sweep", sorted(p.stem for p in (CONF_DIR / "sweep").glob("*.yaml")))
def test_every_sweep_composes(sweep):
    cfg = compose_cfg("maddpg", "+experiment=cca", f"+sweep={sweep}", hydra_cfg=True)
    assert cfg.hydra.sweeper.params


@pytest.mark.parametrize(
    "launcher", sorted(p.stem for p in (CONF_DIR / "hydra/launcher").glob("*"))
)
def test_every_launcher_composes(launcher):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    cfg = compose_cfg("maddpg", f"hydra/launcher={launcher}", hydra_cfg=True)
    assert "_target_" in cfg.hydra.launcher


def test_evaluate_loads_a_trained_policy_file_with_its_own_observation(tmp_path):
    from effcov import EffectiveCoverageEnv
    from trainers.models import make_actor, save_policy

    trained = {"observation": "full", "information": "global", "max_steps": 15}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **trained)
    model = {"hidden_units": 8, "depth": 1, "share_params": True}
    actor = make_actor(env, **model)
    save_policy(tmp_path / "run+7" / "policy.pt", actor, trained, model)  # a + in a folder
    policy_file = tmp_path / "run+7" / "policy.pt"
    cfg = compose_cfg("evaluate", *TINY_EVAL, f"compare=[{policy_file},{policy_file}+connectivity]")
    assert cfg.env.observation != "full"  # the evaluation's own task observes otherwise
    payload = evaluate(cfg, tmp_path / "eval")
    assert list(payload["results"]) == ["run+7", "run+7+connectivity"]
    assert list((tmp_path / "eval" / "episodes").glob("run+7+connectivity_ep0.gif"))
    # the saved actor itself on the evaluation's task, observing and knowing as it was trained
    task = {**OmegaConf.to_container(cfg.env), "observation": "full", "information": "global"}
    metrics, _ = evaluate_policy(actor, task, episodes=cfg.episodes, seed=cfg.seed)
    assert payload["results"]["run+7"] == summarize(metrics, seed=cfg.seed)


def test_information_runs_every_policy_file_on_what_it_says_the_agents_know(tmp_path):
    from effcov import EffectiveCoverageEnv
    from trainers.models import make_actor, save_policy

    trained = {"observation": "team_local", "information": "memory", "max_steps": 15}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **trained)
    model = {"hidden_units": 8, "depth": 1, "share_params": True}
    policy_file = tmp_path / "run" / "policy.pt"
    save_policy(policy_file, make_actor(env, **model), trained, model)
    _, own = build_policy(str(policy_file), {"information": "global"}, safety=False)
    assert own["information"] == "memory" and own["observation"] == "team_local"  # the file's
    _, told = build_policy(str(policy_file), {}, safety=False, information="global")
    assert told["information"] == "global" and told["observation"] == "team_local"
    import trainers.evaluate

    seen = []
    real = trainers.evaluate.evaluate_policy

    def spy(policy, params, **kwargs):
        seen.append(params["information"])
        return real(policy, params, **kwargs)

    for information in ("global", "null"):
        cfg = compose_cfg(
            "evaluate", *TINY_EVAL, f"policy={policy_file}", f"information={information}"
        )
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(trainers.evaluate, "evaluate_policy", spy)
            evaluate(cfg, tmp_path / information)
    assert seen == ["global", "memory"]  # told, then the file's own
    actions = {}
    for information in ("memory", "global"):
        policy, params = build_policy(str(policy_file), {}, False, information=information)
        _, rollout = evaluate_policy(policy, params, episodes=6, seed=0)
        actions[information] = rollout["agents", "action"]
    assert not torch.equal(actions["memory"], actions["global"])  # the same weights, told more


def test_report_separates_runs_that_keep_a_default_from_runs_that_override_it(tmp_path):
    _fake_run(tmp_path / "a", "cca", 0, 0.4)
    _fake_run(tmp_path / "b", "cca", 0, 0.8, ["algo.drop_boundary_episodes=false"])
    groups = report([tmp_path / "a", tmp_path / "b"], tmp_path / "out")["groups"]
    assert set(groups) == {"cca", "cca algo.drop_boundary_episodes=false"}
    assert groups["cca"]["coverage_rate"]["mean"] == pytest.approx(0.4)


def test_report_groups_runs_by_resolved_values_not_override_spelling(tmp_path):
    config, choices = "algo:\n  gamma: 0.95\n", "      algo: maddpg\n"
    _fake_run(tmp_path / "a", "cca", 0, 0.4, config=config, choices=choices)
    spelled = ["algo=maddpg", "algo.gamma=0.95"]  # the defaults, spelled out
    _fake_run(tmp_path / "b", "cca", 1, 0.6, spelled, config=config, choices=choices)
    other = "algo:\n  gamma: 0.9\n"
    _fake_run(
        tmp_path / "c",
        "cca",
        0,
        0.9,
        ["algo=masac", "algo.gamma=0.9"],
        config=other,
        choices="      algo: masac\n",
    )
    groups = report([tmp_path], tmp_path / "out")["groups"]
    assert set(groups) == {"cca algo=maddpg algo.gamma=0.95", "cca algo=masac algo.gamma=0.9"}
    pooled = groups["cca algo=maddpg algo.gamma=0.95"]
    assert pooled["seeds"] == 2 and pooled["coverage_rate"]["mean"] == pytest.approx(0.5)


def test_the_paper_figure_sweep_composes_for_mappo():
    cfg = compose_cfg("mappo", "+sweep=fig3_cca_vs_nca", hydra_cfg=True)
    assert cfg.hydra.sweeper.params["+experiment"] == "cca,nca"


def test_evaluate_loads_a_mappo_policy_file_and_runs_it_deterministically(tmp_path):
    from effcov import EffectiveCoverageEnv
    from trainers.models import make_stochastic_actor, save_policy

    trained = {"observation": "team", "action_mode": "waypoint", "max_steps": 15}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **trained)
    model = {"family": "mappo", "hidden_units": 8, "depth": 1, "share_params": True}
    actor = make_stochastic_actor(env, 8, 1, True)
    save_policy(tmp_path / "ppo" / "policy.pt", actor, trained, model)
    policy_file = tmp_path / "ppo" / "policy.pt"
    cfg = compose_cfg("evaluate", *TINY_EVAL, f"compare=[{policy_file}]", "seed=3")
    results = evaluate(cfg, tmp_path / "a")["results"]["ppo"]

    def tanh_loc(td):  # the saved actor by hand: it samples, and tanh(loc) is what acts
        with set_exploration_type(ExplorationType.RANDOM):
            td = actor(td)
        return td.set(("agents", "action"), torch.tanh(td.get(("agents", "loc"))))

    _, params = build_policy(str(policy_file), OmegaConf.to_container(cfg.env), safety=False)
    metrics, _ = evaluate_policy(tanh_loc, params, episodes=cfg.episodes, seed=3)
    assert results == summarize(metrics, seed=3)  # deterministic: tanh(loc), no sampling


def test_policy_files_from_run_folders_of_the_same_name_keep_apart(tmp_path):
    from effcov import EffectiveCoverageEnv
    from trainers.models import make_actor, save_policy

    trained = {"observation": "local", "max_steps": 15}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **trained)
    model = {"hidden_units": 8, "depth": 1, "share_params": True}
    files = []
    for folder in ("sweep_a", "sweep_b", "day_2/sweep_a"):
        files.append(tmp_path / folder / "0_cca" / "policy.pt")
        save_policy(files[-1], make_actor(env, **model), trained, model)
    cfg = compose_cfg("evaluate", *TINY_EVAL, f"compare=[{','.join(map(str, files))}]")
    rows = list(evaluate(cfg, tmp_path / "eval")["results"])
    # one row a policy, each named by as few folders as tell it apart
    assert rows == [f"{tmp_path.name}/sweep_a/0_cca", "sweep_b/0_cca", "day_2/sweep_a/0_cca"]
    twice = str(files[0]).replace("/0_cca/", "//0_cca/")  # the same file, spelt another way
    same = f"compare=[{files[0]},{twice}]"
    with pytest.raises(ValueError, match="the same policy as another entry"):
        evaluate(compose_cfg("evaluate", *TINY_EVAL, same), tmp_path / "eval2")


def test_a_sweep_runs_end_to_end_through_submitit(tmp_path):
    """The SLURM launcher's path (submitit), on the local executor: a two-job sweep."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    import subprocess
    import sys

    tiny = [
        "algo.n_envs=4",
        "env.max_steps=10",
        "algo.total_frames=40",
        "algo.updates_per_batch=2",
        "algo.batch_size=16",
        "algo.hidden_units=16",
        "eval.episodes=2",
        "eval.final_episodes=2",
        "eval.every_frames=40",
        "checkpoint.every_frames=40",
        "logger=none",
        "eval.gif_episodes=0",
        "progress=false",
        "threads=1",
    ]
    cmd = [
        sys.executable,
        "-m",
        "trainers.maddpg",
        "-m",
        "hydra/launcher=slurm_local",
        "+experiment=cca",
        "seed=0,1",
        f"hydra.sweep.dir={tmp_path}",
        *tiny,
    ]
    done = subprocess.run(cmd, cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    summaries = sorted(tmp_path.glob("*_cca/summary.json"))
    assert [p.parent.name for p in summaries] == ["0_cca", "1_cca"]
    seeds = [json.loads(p.read_text())["seed"] for p in summaries]
    assert seeds == [0, 1]
    assert list(tmp_path.glob(".submitit/*/*_log.out"))  # submitit ran the jobs


def test_a_sweep_of_evaluations_becomes_one_table_row_per_task_and_policy(tmp_path):
    import subprocess
    import sys

    from trainers.eval_table import eval_table

    cmd = [
        sys.executable,
        "-m",
        "trainers.evaluate",
        "-m",
        "compare=[team,greedy]",
        "env.n_agents=3,5",
        "episodes=3",
        "env.max_steps=5",
        "gif_episodes=0",
        f"hydra.sweep.dir={tmp_path}",
    ]
    done = subprocess.run(cmd, cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = eval_table([tmp_path]).splitlines()
    assert lines[0].startswith("| env.n_agents | policy | coverage_rate")
    assert [line.split(" | ")[:2] for line in lines[2:]] == [
        ["| 3", "team"],
        ["| 3", "greedy"],
        ["| 5", "team"],
        ["| 5", "greedy"],
    ]
    job = json.loads((tmp_path / "1" / "results.json").read_text())["results"]["greedy"]
    assert lines[-1].split(" | ")[2] == f"{job['coverage_rate']['mean']:.3f} [" + (
        f"{job['coverage_rate']['ci_low']:.3f}, {job['coverage_rate']['ci_high']:.3f}]"
    )


def test_the_report_marks_each_runs_time_to_quality_in_its_curves_units():
    from trainers.report import _quality_marks

    runs = {
        "cca": [
            {"summary": {"time_to_quality": {"frames": 1200, "seconds": 30.0}}, "max_steps": 120},
            {"summary": {"time_to_quality": None}, "max_steps": 120},
        ]
    }
    assert _quality_marks(runs, lambda q, run: q["frames"] / run["max_steps"]) == {"cca": [10.0]}
    assert _quality_marks(runs, lambda q, run: q["seconds"]) == {"cca": [30.0]}


@pytest.mark.parametrize(
    "spec,message",
    [
        ("bogus", "policy 'bogus' is neither a policy file (.pt) nor a controller of ['eff"),
        ("", "policy '': name a controller or a policy file"),
        ("/nonexistent/policy", "policy file '/nonexistent/policy' does not exist"),
        ("{folder}", "is a folder: give its policy.pt"),
    ],
)
def test_a_policy_that_is_neither_a_file_nor_a_controller_is_named(tmp_path, spec, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        build_policy(spec.format(folder=tmp_path), {"max_steps": 5}, safety=False)


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (["trainers.maddpg", "algo.gamma=1.5"], "algo.gamma"),
        (["trainers.evaluate", "policy='team:sprad=1'"], "unknown argument(s) ['sprad']"),
        (["trainers.export", "policy=missing.pt"], "missing.pt"),
        (["trainers.report", "missing_folder"], "missing_folder"),
    ],
)
def test_a_command_given_bad_input_says_why_in_one_line_and_exits_1(tmp_path, command, message):
    import os
    import subprocess
    import sys

    module, *args = command
    if module.startswith(("trainers.maddpg", "trainers.evaluate")):
        args.append(f"hydra.run.dir={tmp_path}")
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    done = subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**env, "PYTHONPATH": str(CONF_DIR.parent)},
    )
    said = done.stdout + done.stderr
    assert done.returncode == 1, said[-2000:]
    assert message in said and "Traceback" not in said, said[-2000:]
    assert list(tmp_path.iterdir()) == []  # no run folder, no log: nothing was run
