"""The ``rss-gym`` command."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported: headless rendering

import click
import gymnasium as gym

from rss_gym import __version__
from rss_gym.atomic_files import atomic_text, refuse_existing
from rss_gym.benchmark import EvalRun, load_config, run_benchmark, run_eval
from rss_gym.benchmark.compare import Run, render_comparison
from rss_gym.benchmark.cost import estimate_run
from rss_gym.benchmark.packaged import packaged_config
from rss_gym.benchmark.pipeline import cached_suites
from rss_gym.benchmark.report import write_report
from rss_gym.demos import collect_demos
from rss_gym.demos.lerobot import export_lerobot
from rss_gym.demos.relabel import collect_relabelled
from rss_gym.demos.rollout import DemoJob, run_demo, run_many
from rss_gym.evaluation.env_source import env_source
from rss_gym.evaluation.policy_source import load_actor, recorded_training
from rss_gym.evaluation.results import EpisodeRow, read_rows
from rss_gym.expert_success import expert_success, success_table
from rss_gym.language import PERTURBATIONS, SimilarityFilter, make_teacher
from rss_gym.language import perturb as apply
from rss_gym.language.registry import parse_spec
from rss_gym.language.rewrite_sources import GRAMMAR, PACKAGED
from rss_gym.policies.protocol import resolve_device
from rss_gym.registration import LIBERO_SUITES
from rss_gym.tasks import suite, suites, tasks
from rss_gym.video import VideoWriter, caption


def _suites(value: str) -> list[str]:
    names = suites() if value == "all" else [v.strip() for v in value.split(",")]
    return [suite(n).name for n in names]  # validates each name


def _envs(value: str) -> list[str]:
    """``--env``'s envs by the names rows give them (each checked: it exists, it says its instruction)."""
    names = suites() if value == "all" else [v.strip() for v in value.split(",") if v.strip()]
    return [env_source(n).name for n in names]


DEVICE = click.option(
    "--device",
    default="auto",
    show_default=True,
    help="where the policy runs: auto (CUDA when torch sees one, else the CPU), cpu, cuda or cuda:N",
)


class _Commands(click.Group):
    """Errors reach the user as one line on stderr, exit status 1: a bad option value as click words
    it, an error of the library as its message (``--debug`` or ``RSS_GYM_DEBUG=1``: the traceback)."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except click.UsageError as e:
            name = e.ctx.command_path if e.ctx is not None else "rss-gym"
            click.echo(f"error: {e.format_message()} (see {name} --help)", err=True)
            ctx.exit(1)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except Exception as e:  # noqa: BLE001 - every error is reported, none swallowed
            if ctx.params.get("debug") or os.environ.get("RSS_GYM_DEBUG"):
                raise
            kind = (
                ""
                if isinstance(e, (ValueError, FileNotFoundError, FileExistsError, KeyError))
                else f"{type(e).__name__}: "
            )
            message = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
            click.echo(f"error: {kind}{message} (--debug for the traceback)", err=True)
            ctx.exit(1)


class _List(click.ParamType):
    """A comma-separated list, each item converted by ``cast``: ``1,1.5,2``."""

    def __init__(self, cast=str, item: str = "text", items: str | None = None):
        self.cast, self.item, self.name = cast, item, f"comma-separated {items or item + 's'}"

    def convert(self, value, param, ctx):
        if isinstance(value, list):
            return value
        out = []
        for item in (v.strip() for v in str(value).split(",")):
            if not item:
                continue
            try:
                out.append(self.cast(item))
            except ValueError:
                self.fail(f"{item!r} in {value!r} is not a {self.item}", param, ctx)
        if not out:
            self.fail(f"{value!r} names nothing", param, ctx)
        return out


COUNT = click.IntRange(min=1)
OVERWRITE = click.option("--overwrite", is_flag=True, help="replace this command's own earlier output at the path")


def _suite_outputs(out: str, names: list[str]) -> list[Path]:
    """The HDF5 file of each suite ``collect`` writes: ``out`` itself for one suite, else
    ``<out stem>_<suite><suffix>`` beside it."""
    path = Path(out)
    if len(names) == 1:
        return [path]
    return [path.with_name(f"{path.stem}_{name}{path.suffix or '.hdf5'}") for name in names]


@click.group(cls=_Commands)
@click.version_option(__version__, prog_name="rss-gym")
@click.option("--debug", is_flag=True, help="show the full traceback of an error")
def main(debug: bool) -> None:
    """rss-gym: language robustness of language-conditioned robot policies."""


@main.command()
@click.option(
    "--suites",
    "--suite",
    "suite_names",
    default=None,
    help="comma-separated suites or 'all' (several: one file per suite, OUT's name + _<suite>)",
)
@click.option(
    "--env",
    "env_id",
    default=None,
    help="instead of --suites: another rss-gym env, e.g. rss_gym/MetaWorldMT10Lang-v0 or libero_object",
)
@click.option(
    "--env-kwargs",
    default=None,
    help="with --env: JSON of what else the env is made with, e.g. '{\"object_states\": true}' (LIBERO)",
)
@click.option("--episodes-per-task", default=50, show_default=True, type=COUNT)
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="HDF5 file to write")
@click.option(
    "--tasks",
    default=None,
    type=_List(int, "task index", "task indices"),
    help="comma-separated task indices (default: all)",
)
@click.option("--noise", default=0.1, show_default=True, type=float, help="expert action noise")
@click.option("--obs-mode", default="state", show_default=True, type=click.Choice(["state", "pixels", "state+pixels"]))
@click.option("--image-size", default=128, show_default=True, type=COUNT)
@click.option("--wrist-camera", is_flag=True, help="pixel modes: also the eye-in-hand image")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--workers", default=None, type=COUNT, help="processes (default: one per core)")
@click.option(
    "--policy",
    "policy_source",
    default=None,
    help="DAgger: roll this policy out (a checkpoint, sb3:FILE.zip or module:function) and label its states with the expert",
)
@click.option(
    "--beta",
    default=0.5,
    show_default=True,
    type=float,
    help="with --policy: chance of the expert's action per step (DaggerConfig's default; 0: the policy's alone)",
)
@OVERWRITE
def collect(
    suite_names, env_id, env_kwargs, episodes_per_task, out, tasks, noise, obs_mode, image_size, wrist_camera, seed,
    workers, policy_source, beta, overwrite,
) -> None:  # fmt: skip
    """Collect scripted-expert demonstrations into a robomimic-layout HDF5 file.

    With --policy, collect a policy's own rollouts instead (from initial states of their own), every
    state labelled with the expert's action: DAgger's data, marked as relabelled in the file."""

    if (suite_names is None) == (env_id is None):
        raise click.UsageError("give --suites or --env")
    if policy_source is not None and env_id is not None:
        raise click.UsageError("--policy rolls out on Tabletop --suites (their expert labels any state)")
    if env_kwargs is not None and env_id is None:
        raise click.UsageError("--env-kwargs goes with --env")
    kwargs = json.loads(env_kwargs) if env_kwargs else {}
    if not isinstance(kwargs, dict):
        raise click.BadParameter(f"{env_kwargs!r} is not a JSON object of keyword arguments", param_hint="--env-kwargs")
    env_id = LIBERO_SUITES[env_id][0] if env_id in LIBERO_SUITES else env_id
    names = [None] if env_id is not None else _suites(suite_names)
    paths = [Path(out)] if env_id is not None else _suite_outputs(out, names)
    for path in paths:  # before any episode runs
        refuse_existing(path, overwrite)
    act = load_actor(policy_source).act_fn() if policy_source is not None else None
    for name, path in zip(names, paths, strict=True):
        if act is not None:
            summary = collect_relabelled(
                act, name, path, episodes_per_task, tasks, beta, seed, obs_mode=obs_mode, image_size=image_size
            )
            click.echo(json.dumps(summary))
            click.echo(f"wrote {summary['rollouts']} relabelled rollouts to {path}")
            continue
        summary = collect_demos(
            name,
            path,
            episodes_per_task,
            tasks,
            noise,
            seed,
            obs_mode,
            image_size,
            workers,
            env_id=env_id,
            wrist_camera=wrist_camera,
            env_kwargs=kwargs,
        )
        click.echo(json.dumps(summary))
        click.echo(f"wrote {summary['demos']} demos to {path}")


@main.command("export-lerobot")
@click.argument("demos", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False),
    help="the dataset's root (only meta/, data/, videos/ written)",
)
@click.option("--fps", default=25, show_default=True, type=COUNT, help="frames per second (the envs' 25 Hz)")
@OVERWRITE
def export_lerobot_(demos, out, fps, overwrite) -> None:
    """Write a demonstration file (from `collect`) as a LeRobotDataset (format v3.0)."""

    summary = export_lerobot(demos, out, fps=fps, overwrite=overwrite)
    click.echo(json.dumps(summary))
    click.echo(f"wrote a LeRobotDataset to {out}: LeRobotDataset('<any id>', root='{out}')")


@main.command()
@click.option("--suites", "suite_names", default="all", show_default=True, help="comma-separated suites or 'all'")
@click.option("--episodes", default=50, show_default=True, type=COUNT, help="episodes per task")
@click.option(
    "--env", "env_ids", multiple=True, help="another rss-gym env with an expert (then --suites defaults to none)"
)
@click.option(
    "--tasks",
    default=None,
    type=_List(int, "task index", "task indices"),
    help="with --env: comma-separated task indices (default: all)",
)
@click.option("--out", default=None, type=click.Path(dir_okay=False), help="also write the table here")
@click.option("--workers", default=None, type=COUNT)
@OVERWRITE
def experts(suite_names, episodes, env_ids, tasks, out, workers, overwrite) -> None:
    """Measure each scripted expert's success per task and print a markdown table."""

    if tasks is not None and not env_ids:
        raise click.UsageError("--tasks picks tasks of the --env envs; give --env (the suites run all their tasks)")
    if out:
        refuse_existing(out, overwrite)
    suites = [] if env_ids and suite_names == "all" else _suites(suite_names)
    rows = expert_success(suites, episodes, workers=workers, env_ids=env_ids, env_tasks=tasks)
    table = success_table(rows)
    click.echo(table)
    if out:
        atomic_text(out, table + "\n")
        click.echo(f"wrote {out}")
    worst = min(r.rate for r in rows)
    click.echo(f"lowest task success: {100 * worst:.0f}%")


@main.command()
@click.option("--out", default="runs/demo", show_default=True, type=click.Path(file_okay=False))
@click.option("--suites", "suite_names", default="all", show_default=True)
@click.option("--tasks-per-suite", default=3, show_default=True, type=COUNT)
@click.option("--size", default=384, show_default=True, type=COUNT, help="video frame size (pixels)")
@click.option("--workers", default=None, type=COUNT)
@OVERWRITE
def demo(out, suite_names, tasks_per_suite, size, workers, overwrite) -> None:
    """Run each suite's expert on a few tasks; write one captioned video per suite (OUT/<suite>.mp4)."""

    names = _suites(suite_names)
    for name in names:
        refuse_existing(Path(out) / f"{name}.mp4", overwrite)
    jobs = []
    for name in names:
        n = len(suite(name).tasks)
        for i in range(min(tasks_per_suite, n)):
            jobs.append(DemoJob(name, (i * n) // tasks_per_suite, 0, record=False, frames=True, frame_size=size))
    runs = list(run_many(run_demo, jobs, workers))
    for name in names:
        path = Path(out) / f"{name}.mp4"
        with VideoWriter(path) as video:
            for run in (r for r in runs if r.job.suite == name):
                status = "success" if run.success else "failure"
                for frame in run.frames:
                    video.write(caption(frame, f"{run.instruction}  [{run.task_id}]"))
                for _ in range(12):  # hold the last frame for half a second, with the outcome
                    video.write(caption(run.frames[-1], f"{run.instruction}  [{status}]"))
        ok = sum(r.success for r in runs if r.job.suite == name)
        total = sum(1 for r in runs if r.job.suite == name)
        click.echo(f"{name}: {ok}/{total} expert episodes succeeded; video: {path} ({video.frames} frames)")


def _params(items: tuple[str, ...]) -> dict:

    if not items:
        return {}
    return parse_spec("origin:" + ",".join(items))[0][1]


@main.command()
@click.argument("text", required=False)
@click.option("--all", "all_", is_flag=True, help="every registered perturbation")
@click.option("--name", "names", multiple=True, help="a perturbation or composition, e.g. mask or 'r1+mask:p=0.2'")
@click.option("--param", "params", multiple=True, help="key=value for a single --name, e.g. p=0.6")
@click.option("--suite", "suite_name", default=None, help="instead of TEXT: every task of this suite")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--markdown", is_flag=True, help="print a markdown table")
def perturb(text, all_, names, params, suite_name, seed, markdown) -> None:
    """Print perturbations of TEXT (or of each task of --suite)."""

    if (text is None) == (suite_name is None):
        raise click.UsageError("give a TEXT or --suite, not both")
    chosen = list(PERTURBATIONS) if all_ or not names else list(names)
    kwargs = _params(params)
    if kwargs and len(chosen) > 1:
        raise click.UsageError("--param applies to a single --name")
    # swap draws another task's instruction: for a TEXT, any task of the suites
    everyone = tuple(t.instruction for name in suites() for t in tasks(name))
    items = [(text, None, (), everyone)]
    if suite_name is not None:
        env = gym.make(suite(suite_name).env_id)
        items = []
        for t in tasks(suite_name):  # the scene's own objects serve as R4's distractors
            info = env.reset(options={"task": t.index, "init_state": 0})[1]
            items.append((t.instruction, t.intent, info["distractors"], info["alternatives"]))
    if markdown:
        click.echo("| instruction | " + " | ".join(chosen) + " |")
        click.echo("|---" * (len(chosen) + 1) + "|")
    for i, (instruction, intent, distractors, alternatives) in enumerate(items):
        outs = [
            apply(
                n,
                instruction,
                seed=seed + i,
                intent=intent,
                distractors=distractors,
                alternatives=alternatives,
                **kwargs,
            )
            for n in chosen
        ]
        if markdown:
            click.echo(f"| {instruction} | " + " | ".join(o.replace("|", "/") for o in outs) + " |")
        else:
            for n, o in zip(chosen, outs, strict=True):
                click.echo(f"{n:>10}  {o}")


@main.command()
@click.option("--suite", "suite_name", required=True)
@click.option(
    "--teacher", "teacher_name", default="grammar", show_default=True, help="grammar, grammar-eval, file, http"
)
@click.option("-k", "k", default=16, show_default=True, type=COUNT, help="paraphrases per instruction")
@click.option("--variant", default="multi", show_default=True, help="multi, r0, r1, r2, r3 or r4")
@click.option("--out", required=True, type=click.Path(dir_okay=False))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--path", default=None, help="file teacher: the JSON/YAML table")
@click.option("--base-url", default=None, help="http teacher: e.g. http://127.0.0.1:8000/v1")
@click.option("--model", default=None, help="http teacher: the model name")
@click.option("--min-similarity", default=None, type=float, help="drop paraphrases under this MiniLM similarity")
@OVERWRITE
def paraphrase(
    suite_name, teacher_name, k, variant, out, seed, path, base_url, model, min_similarity, overwrite
) -> None:
    """Write the paraphrase neighbourhood of each task of a suite to a JSON file."""

    refuse_existing(out, overwrite)
    kwargs = {"file": {"path": path}, "http": {"base_url": base_url, "model": model}}.get(teacher_name, {})
    teacher = make_teacher(teacher_name, **kwargs)
    if min_similarity is not None:
        teacher = SimilarityFilter(teacher, min_similarity)
    table = {
        t.instruction: teacher.paraphrases(t.instruction, k, seed=seed, variant=variant, intent=t.intent)
        for t in tasks(suite_name)
    }
    atomic_text(out, json.dumps(table, indent=2) + "\n")
    click.echo(f"wrote {len(table)} neighbourhoods of {k} {variant} rewrites from {teacher!r} to {out}")


@main.command()
@click.option(
    "--quick",
    "preset",
    flag_value="quick",
    default=True,
    help="the quick preset (default; 15-65 min on 2 cores, by the machine: see --estimate)",
)
@click.option("--full", "preset", flag_value="full", help="the paper's protocol (50 episodes per task)")
@click.option(
    "--config",
    "config_path",
    default=None,
    help="YAML merged over the preset, or a packaged config's name (a regime such as flow-untrained, or table4-ood, ...; see docs/guide/benchmark.md)",
)
@click.option("--name", default=None, help="run name (default: the preset's name)")
@click.option(
    "--runs", default="runs", show_default=True, type=click.Path(file_okay=False), help="where runs/<name>/ goes"
)
@click.option("--resume", is_flag=True, help="finish an interrupted run (same config), losing and repeating nothing")
@click.option("--backend", default="local", show_default=True, type=click.Choice(["local", "ray"]))
@click.option("--address", default=None, help="Ray cluster address (default: start a local one)")
@click.option("--workers", default=None, type=COUNT, help="local processes (default: one per core)")
@click.option("--estimate", is_flag=True, help="print the plan and its time estimate on this machine, and run nothing")
@click.option(
    "--device",
    default="auto",
    show_default=True,
    help="where the policies train: auto (CUDA when torch sees one, else the CPU), cpu, cuda or cuda:N; "
    "demos and evaluation run in CPU workers",
)
def benchmark(preset, config_path, name, runs, resume, backend, address, workers, estimate, device) -> None:
    """Collect demos, train base and MCSI policies, evaluate {base, +RAS, +MCSI, +RAS & MCSI}, report."""

    overrides = {} if workers is None else {"workers": workers}
    if config_path is not None and not Path(config_path).is_file():
        try:
            config_path = packaged_config(config_path)
        except ValueError as e:
            raise click.BadParameter(str(e), param_hint="--config") from None
    config = load_config(config_path, preset=preset, **overrides)
    try:
        resolve_device(device)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--device") from None
    run_dir = Path(runs) / (name or config.name or config.preset)
    if estimate:
        click.echo(estimate_run(config, device=device, cached=cached_suites(config, run_dir)).describe())
        return
    report = run_benchmark(
        config, run_dir, resume=resume, backend=backend, address=address, log=click.echo, device=device
    )
    click.echo(f"report: {report}")


@main.command("eval")
@click.option(
    "--policy",
    "source",
    required=True,
    help="checkpoint dir, sb3:FILE.zip, openpi://HOST:PORT, lerobot:DIR, or module:attr (the policy protocol)",
)
@click.option(
    "--env",
    "--suites",
    "suite_names",
    default="goal",
    show_default=True,
    help="comma-separated envs: Tabletop suites ('all': the four), Gymnasium ids such as "
    "rss_gym/MetaWorldMT10Lang-v0, or module:factory for your own (its observation carries the instruction)",
)
@DEVICE
@click.option(
    "--perturbations",
    default="Origin,Blank,M4,Simple",
    show_default=True,
    type=_List(str, "label"),
    help="column labels (Origin, M2, R1, ...) or specs",
)
@click.option(
    "--gammas",
    default="1.0,1.5",
    show_default=True,
    type=_List(float, "number"),
    help="steering coefficients (1.0: unsteered)",
)
@click.option("--episodes", default=5, show_default=True, type=COUNT, help="episodes per task and cell")
@click.option("--flow-steps", default=None, type=COUNT, help="denoising steps for a flow policy")
@click.option(
    "--guard",
    default=None,
    type=click.FloatRange(min=0, min_open=True, max=math.inf, max_open=True),
    help="steer by guarded RAS with this tau (ResidualSteering's guard; docs/guide/steering.md): the steered "
    "gammas' rows are +guarded RAS (& MCSI)",
)
@click.option(
    "--out", required=True, type=click.Path(file_okay=False), help="run directory for results.jsonl and report.md"
)
@click.option(
    "--rewrites",
    default=None,
    help="where R0-R4 and Multi come from: a rewrite table file (FileTeacher format), 'handwritten' "
    "(the packaged Goal table), or an OpenAI-compatible URL (with --rewrites-model); default: the grammar",
)
@click.option("--rewrites-model", default=None, help="the model of a --rewrites URL")
@click.option("--rewrites-key-env", default="OPENAI_API_KEY", show_default=True, help="env var of its API key")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--batch", default=10, show_default=True, type=COUNT, help="episodes in lockstep per policy call")
@click.option(
    "--resume",
    is_flag=True,
    help="finish an interrupted run in OUT (same arguments as its run.json), repeating nothing",
)
@OVERWRITE
@click.option("--backend", default="local", show_default=True, type=click.Choice(["local", "ray"]))
@click.option("--address", default=None, help="Ray cluster address (default: start a local one)")
@click.option("--workers", default=None, type=COUNT, help="local processes (default: one per core)")
def eval_(
    source,
    suite_names,
    device,
    perturbations,
    gammas,
    episodes,
    flow_steps,
    guard,
    out,
    rewrites,
    rewrites_model,
    rewrites_key_env,
    seed,
    batch,
    resume,
    overwrite,
    backend,
    address,
    workers,
):
    """Evaluate any policy under perturbations and steering coefficients; write results and a report."""
    if resume and overwrite:
        raise click.UsageError("give --resume or --overwrite, not both")
    if guard is not None and all(g == 1.0 for g in gammas):
        raise click.UsageError(f"--guard {guard:g} steers the steered gammas, and --gammas {gammas} has none")
    if ":" not in source or Path(source).is_dir():
        source = str(Path(source.removeprefix("ckpt:")).resolve())
    run = EvalRun(
        source,
        _envs(suite_names),
        perturbations,
        gammas,
        episodes,
        seed,
        batch,
        flow_steps,
        rewrites=_rewrite_source(rewrites, rewrites_model, rewrites_key_env),
        guard=guard,
        training=recorded_training(source),
    )
    summary, report = run_eval(
        run,
        out,
        resume=resume,
        backend=backend,
        workers=workers,
        address=address,
        overwrite=overwrite,
        device=str(resolve_device(device)),
    )
    rows = read_rows(Path(out) / "results.jsonl")
    for line in eval_summary(rows, summary):
        click.echo(line)
    click.echo(f"report: {report}")


def eval_summary(rows: list[EpisodeRow], summary: dict) -> list[str]:
    """The console lines of an evaluation: success per perturbation and gamma, errors, time."""
    cells: dict[tuple[str, float], list[EpisodeRow]] = {}
    for r in rows:
        cells.setdefault((r.perturbation, r.gamma), []).append(r)
    gammas = sorted({g for _, g in cells})
    labels = list(dict.fromkeys(r.perturbation for r in rows))
    width = max([len("perturbation"), *map(len, labels)])
    lines = [f"{'perturbation':<{width}}  " + "  ".join(f"{'gamma ' + format(g, 'g'):>13}" for g in gammas)]
    for label in labels:
        parts = []
        for g in gammas:
            cell = cells.get((label, g), [])
            ok = sum(r.success for r in cell)
            parts.append(f"{f'{100 * ok / len(cell):.0f}% ({ok}/{len(cell)})' if cell else '-':>13}")
        lines.append(f"{label:<{width}}  " + "  ".join(parts))
    errors = sum(r.error is not None for r in rows)
    lines.append(
        f"{len(rows)} episodes, {errors} ended in an error"
        + (" (counted as failures; see the report's Errors)" if errors else "")
        + f"; this session ran {summary['episodes']} in {summary['units']} units, {summary['seconds']:.1f} s"
    )
    return lines


def _rewrite_source(value: str | None, model: str | None, key_env: str) -> tuple[str, dict | None] | None:
    """``--rewrites`` as (source name, its definition) for ``EvalRun``."""

    if value is None or value == GRAMMAR:
        return None
    if value in PACKAGED:
        return value, None
    if value.startswith(("http://", "https://")):
        if not model:
            raise click.UsageError("--rewrites with a URL needs --rewrites-model")
        return "http", {"http": {"base_url": value, "model": model, "api_key_env": key_env}}
    path = Path(value)
    if not path.is_file():
        raise click.BadParameter(
            f"no rewrite table file {value}; give a file, {list(PACKAGED)} or an http(s):// URL",
            param_hint="--rewrites",
        )
    name = "".join(c if c.isalnum() or c in "_-" else "-" for c in path.stem) or "file"
    if name == GRAMMAR or name in PACKAGED:
        name = f"file-{name}"  # a user's file is never taken for a built-in source
    return name, {"file": str(path.resolve())}


@main.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("--out", default=None, type=click.Path(dir_okay=False), help="also write the markdown here")
@click.option(
    "--against",
    default=None,
    type=click.Path(exists=True, file_okay=False),
    help="also compare every run's methods with this run's base (e.g. an untrained-null regime's)",
)
@OVERWRITE
def compare(run_dirs, out, against, overwrite) -> None:
    """Put runs side by side: Table 1 per method and run, each method's change from its run's base."""
    if out is not None:
        refuse_existing(Path(out), overwrite)
    text = render_comparison([Run(d) for d in run_dirs], Run(against) if against else None)
    click.echo(text, nl=False)
    if out is not None:
        atomic_text(Path(out), text)


@main.command()
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False))
@OVERWRITE
def report(run_dir, overwrite) -> None:
    """Rebuild RUN_DIR/report.md and its plots from RUN_DIR/results.jsonl."""

    refuse_existing(Path(run_dir) / "report.md", overwrite)
    click.echo(f"wrote {write_report(run_dir)}")


if __name__ == "__main__":
    sys.exit(main())
