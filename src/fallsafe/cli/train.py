"""`fallsafe train <method>`: one subcommand per method, its flags taken from the method's
config model (type, default and help from each field), plus `--config FILE`, `--set
KEY=VALUE`, `--out` and `--resume`."""

from __future__ import annotations

import inspect
import types
import typing
from collections.abc import Callable
from importlib import import_module
from pathlib import Path
from typing import Any

import typer
from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticUndefined

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import validation_message
from fallsafe.learn.artifacts import check_out_folder
from fallsafe.methods import TRAINERS

train_app = typer.Typer(
    help="Train a method's policy. Example: fallsafe train balance --method adaptive",
    no_args_is_help=True,
)


SET_HELP = "any setting KEY=VALUE (docs/<method>.md lists them; a.b=V for nested ones)"


def _config(
    cls: type[BaseModel],
    path: Path | None,
    overrides: dict[str, Any],
    sets: list[str] | None = None,
):
    """`cls` from the YAML file at `path` (if any), then the `--set KEY=VALUE` settings,
    then the named flags that were given; invalid settings end in one line naming the
    field."""
    from fallsafe.cli.region import _read_yaml, _task_args

    settings = _read_yaml(path) if path else {}
    for key, value in _task_args(sets or [], flag="--set").items():
        *parents, leaf = key.split(".")
        node = settings
        for part in parents:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise FallsafeError(f"--set {key}: '{part}' is not a group of settings")
            node = child
        node[leaf] = value
    settings.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return cls(**settings)
    except ValidationError as err:
        raise FallsafeError(validation_message(err, cls)) from None


def _flag_type(annotation: Any) -> type:
    """The command-line type of a config field: int, float, bool or str (a choice, a path)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        return _flag_type(args[0])
    if annotation in (int, float, bool):
        return annotation
    return str


def _field_help(field) -> str:
    default = field.get_default(call_default_factory=True)
    # not in brackets: the help's rich markup would take "[postural]" for a style tag
    shown = "" if default is PydanticUndefined else f" (default: {default})"
    return f"{field.description or ''}{shown}"


def train_command(
    name: str,
    config_class: str,
    flags: dict[str, str],
    extra: dict[str, tuple[type, Any]] | None = None,
    out_help: str = "run folder",
    resume: bool = True,
) -> Callable[[Callable], Callable]:
    """Register `fallsafe train NAME`: `flags` maps each option (`--flag-name`) to a field of
    `config_class` ("module:Class"), whose type, default and description make the option;
    `extra` adds options that are not config fields (name: (type, typer.Option)). The
    decorated function gets `make_config(**more)` (the config from --config, --set, the
    flags and `more`), `out`, `resume` (if the method resumes) and the extra options."""
    module, _, cls_name = config_class.partition(":")
    cls: type[BaseModel] = getattr(import_module(module), cls_name)

    def decorate(body: Callable) -> Callable:
        params = [
            ("config", Path | None, typer.Option(None, "--config", help="YAML file of settings")),
            ("sets", list[str] | None, typer.Option(None, "--set", help=SET_HELP)),
        ]
        for flag, field_name in flags.items():
            field = cls.model_fields[field_name]
            option = typer.Option(None, f"--{flag.replace('_', '-')}", help=_field_help(field))
            params.append((flag, _flag_type(field.annotation) | None, option))
        for flag, (kind, option) in (extra or {}).items():
            params.append((flag, kind, option))
        params.append(("out", Path | None, typer.Option(None, help=out_help)))
        if resume:
            help_ = "continue from the run folder's checkpoint"
            params.append(("resume", bool, typer.Option(False, help=help_)))

        def command(**kwargs: Any) -> None:
            path, sets = kwargs.pop("config"), kwargs.pop("sets")
            overrides = {flags[f]: kwargs.pop(f) for f in flags}

            def make_config(**more: Any) -> BaseModel:
                given = {**overrides, **{k: v for k, v in more.items() if v is not None}}
                return _config(cls, path, given, sets)

            body(make_config, **kwargs)

        command.__signature__ = inspect.Signature(
            [
                inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=o, annotation=t)
                for n, t, o in params
            ]
        )
        command.__annotations__ = {n: t for n, t, _ in params}
        command.__doc__ = body.__doc__
        command.__name__ = body.__name__
        train_app.command(name)(command)
        return body

    return decorate


@train_command(
    "balance",
    TRAINERS["balance"][0],
    {
        "problem": "problem",
        "method": "method",
        "algorithm": "algorithm",
        "steps": "total_steps",
        "batch": "batch",
        "envs": "n_envs",
        "seed": "seed",
    },  # fmt: skip
    extra={"thesis_budget": (bool, typer.Option(False, help="TRPO, batch 50000, 1200 iterations"))},
    out_help="run folder [runs/balance/PROBLEM-METHOD-sSEED]",
)
def balance(make_config, out: Path | None, resume: bool, thesis_budget: bool) -> None:
    """Train the residual push-recovery policy of the COMAN-like humanoid (thesis 3.2).

    Writes policy.zip, manifest.json and curve.json (learning curve with the stability
    region measured on one fixed protocol) under --out; checkpoints as it goes.

    Example: fallsafe train balance --problem postural --method adaptive --steps 200000
    """
    from fallsafe.methods.balance import BalanceTraining
    from fallsafe.methods.balance.config import thesis_full_budget

    cfg = make_config()
    if thesis_budget:
        cfg = thesis_full_budget(cfg)
    out = out or Path("runs/balance") / f"{cfg.problem}-{cfg.method}-s{cfg.seed}"
    print(
        f"training balance ({cfg.problem}, {cfg.method}, {cfg.algorithm.upper()}): "
        f"{cfg.total_steps} steps in batches of {cfg.batch} -> {out}"
    )
    manifest = BalanceTraining(cfg, out, resume=resume).run()
    region = manifest["metrics"]["region"]
    print(
        f"done in {manifest['wall_time_s']:.0f} s: region {region['area_N2']:.0f} N^2, "
        f"largest push per direction {[round(f) for f in region['max_force_N']]} N"
    )


@train_command(
    "falling",
    TRAINERS["falling"][0],
    {"iterations": "iterations", "seed": "seed"},
    out_help="run folder [runs/falling/mixture-sSEED]",
)
def falling(make_config, out: Path | None, resume: bool) -> None:
    """Train the safe-falling mixture of actor-critics on the abstract model (thesis 3.1).

    Writes policy.pt, manifest.json and curve.json (the policy's mean fall score beside
    the dynamic-programming planner's on fixed initial states) under --out; checkpoints as
    it goes.

    Example: fallsafe train falling --iterations 200
    """
    from fallsafe.methods.falling.train import FallingTraining

    cfg = make_config()
    out = out or Path("runs/falling") / f"mixture-s{cfg.seed}"
    print(f"training falling (mixture of actor-critics): {cfg.iterations} iterations -> {out}")
    manifest = FallingTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done in {manifest['wall_time_s']:.0f} s: mean fall score {m['policy_mean_reward']:.4f} "
        f"(DP {m['dp_mean_reward']:.4f}), mean largest impulse "
        f"{m['policy_mean_max_impulse']:.3f} N s (DP {m['dp_mean_max_impulse']:.3f})"
    )


@train_command(
    "transfer",
    TRAINERS["transfer"][0],
    {
        "task": "task",
        "method": "method",
        "steps": "total_steps",
        "horizon": "horizon",
        "error": "error",
        "reference": "reference",
        "seed": "seed",
    },  # fmt: skip
    extra={
        "observable": (
            str | None,
            typer.Option(
                None, help="ablation: comma-separated parameters given as mu [the task's split]"
            ),
        )
    },
    out_help="run folder [runs/transfer/TASK-METHOD-sSEED]",
)
def transfer(make_config, out: Path | None, resume: bool, observable: str | None) -> None:
    """Train a zero-shot transfer policy (thesis chapter 5): error-aware (eap), domain
    randomisation (dr) or universal policy (up), on a task with hidden parameters.

    Writes policy.zip, error_function.pt (eap), curve.json and manifest.json (with the
    returns on unseen testing environments) under --out; checkpoints as it goes.

    Example: fallsafe train transfer --task cartpole --method eap --steps 200000
    """
    from fallsafe.methods.transfer.train import TransferTraining

    cfg = make_config(observable=observable.split(",") if observable else None)
    out = out or Path("runs/transfer") / f"{cfg.task}-{cfg.method}-s{cfg.seed}"
    print(f"training transfer ({cfg.task}, {cfg.method}): {cfg.total_steps} steps -> {out}")
    manifest = TransferTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done in {manifest['wall_time_s']:.0f} s: return on {len(m['test_returns'])} unseen "
        f"environments {m['test_mean_return']:.1f} +/- {m['test_std_return']:.1f} "
        f"(nominal environment {m['nominal_return']:.1f})"
    )


@train_command(
    "human-walk",
    TRAINERS["human-walk"][0],
    {"steps": "total_steps", "envs": "n_envs", "seed": "seed"},
    out_help="run folder [runs/human-walk/sSEED]",
)
def human_walk(make_config, out: Path | None, resume: bool) -> None:
    """Train the human walking policy (PPO, imitation of the reference gait, pushes).

    Hours on 2 cores: run it in the background; it checkpoints every 10 iterations and
    continues with --resume. Writes policy.zip, manifest.json, curve.json and TensorBoard
    logs under --out.

    Example: fallsafe train human-walk --steps 200000 --out runs/human-walk/try
    """
    from fallsafe.methods.assist import WalkingTraining

    cfg = make_config()
    out = out or Path("runs/human-walk") / f"s{cfg.seed}"
    print(f"training human-walk: {cfg.total_steps} steps -> {out}")
    manifest = WalkingTraining(cfg, out, resume=resume).run()
    print(
        f"done: {manifest['steps']} steps in {manifest['wall_time_s']:.0f} s; "
        f"walked {manifest['metrics']['mean_seconds_last_5']} s on average -> {out}"
    )


@train_command(
    "fall-predictor",
    "fallsafe.methods.assist.config:PredictorConfig",
    {
        "sensors": "sensors",
        "device": "actuation",
        "samples": "samples",
        "human_policy": "human_policy",
        "workers": "workers",
        "seed": "seed",
    },  # fmt: skip
    out_help="folder to write [runs/fall-predictor/SENSORS-DEVICE]",
    resume=False,
)
def fall_predictor(make_config, out: Path | None) -> None:
    """Train the exoskeleton's fall predictor (thesis 4.3): an RBF SVM on the device's own
    sensors, from pushed walks of the human policy labelled by whether they fall.

    Writes predictor.skops (the scikit-learn pipeline, no pickle) and predictor.json (its
    design, data and metrics: cross-validated accuracy, accuracy on unseen bodies,
    precision and recall for falls, lead time, false alarms) under --out.

    Example: fallsafe train fall-predictor --sensors both --samples 5000 --out runs/fp
    """
    from fallsafe.methods.assist.predictor import train_predictor

    cfg = make_config()
    out = out or Path("runs/fall-predictor") / f"{cfg.sensors}-{cfg.actuation}"
    check_out_folder(out)
    print(f"training the fall predictor: {cfg.samples} samples, {cfg.sensors}-{cfg.actuation}")
    card = train_predictor(cfg, out)
    m = card["metrics"]
    lead = m["lead_time"]["median_lead_time_s"]
    print(
        f"done in {card['wall_time_s']:.0f} s: {m['cv_accuracy']:.1%} "
        f"cross-validated accuracy ({m['cv_accuracy_by_walk']:.1%} with walks held out), "
        f"{m['unseen_bodies']['accuracy']:.1%} on unseen bodies, "
        f"median lead time {'-' if lead is None else f'{lead:.2f} s'}, "
        f"{m['false_alarms']['alarms_per_minute']:.1f} false alarms per minute -> {out}"
    )


@train_command(
    "recovery",
    TRAINERS["recovery"][0],
    {
        "device": "actuation",
        "sensors": "sensors",
        "steps": "total_steps",
        "human_policy": "human_policy",
        "seed": "seed",
    },  # fmt: skip
    extra={
        "predictor": (
            str | None,
            typer.Option(None, help="fall predictor folder: train switched by it"),
        )
    },
    out_help="run folder [runs/recovery/SENSORS-DEVICE-sSEED]",
)
def recovery(make_config, out: Path | None, resume: bool, predictor: str | None) -> None:
    """Train the exoskeleton's recovery policy (thesis 4.3): PPO on the device's own
    sensors, hip torques added while the human policy walks, pushes from every direction.

    Checkpoints every 10 iterations and continues with --resume; progress on the console
    and in TensorBoard (<out>/tensorboard). Writes policy.zip, curve.json and
    manifest.json under --out.

    Example: fallsafe train recovery --device 2d --sensors both --steps 200000
    """
    from fallsafe.methods.assist.recovery import RecoveryTraining

    switched = {"predictor": predictor, "switch": "predictor"} if predictor else {}
    cfg = make_config(**switched)
    out = out or Path("runs/recovery") / f"{cfg.sensors}-{cfg.actuation}-s{cfg.seed}"
    check_out_folder(out)
    print(f"training recovery ({cfg.sensors}-{cfg.actuation}): {cfg.total_steps} steps -> {out}")
    manifest = RecoveryTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done: {manifest['steps']} steps in {manifest['wall_time_s']:.0f} s; return "
        f"{m['mean_return_last_5']}, fell {m['fell_last_5']} -> {out}"
    )


@train_command(
    "relay",
    TRAINERS["relay"][0],
    {
        "task": "task",
        "method": "method",
        "steps_per_node": "steps_per_node",
        "node_rounds": "node_rounds",
        "max_nodes": "max_nodes",
        "chains": "chains",
        "alpha": "alpha",
        "sequence_from": "sequence_from",
        "switch": "switch",
        "seed": "seed",
    },  # fmt: skip
    out_help="run folder [runs/relay/TASK-METHOD-sSEED]",
)
def relay(make_config, out: Path | None, resume: bool) -> None:
    """Learn a relay graph of policies (thesis 3.3) or one of its baselines.

    Writes graph/ (graph.json, node_K.zip), curve.json (return and success from the
    task's own start against samples) and manifest.json under --out; checkpoints after
    every node and every round of the node in training. A resume may raise --max-nodes:
    a chain that ran out of nodes goes on.

    Example: fallsafe train relay --task fallsafe/CartpoleSwingUp-v0 --method auto
             fallsafe train relay --task fallsafe/HumanoidOffPlane-v0 --method manual
                 --switch best
    """
    from fallsafe.methods.relay import RelayTraining

    cfg = make_config()
    name = cfg.task.split("/")[-1].removesuffix("-v0").lower()
    out = out or Path("runs/relay") / f"{name}-{cfg.method}-s{cfg.seed}"
    print(f"training relay {cfg.method} on {cfg.task} -> {out}")
    manifest = RelayTraining(cfg, out, resume=resume).run()
    print(
        f"done: {manifest['nodes']} nodes, {manifest['steps']} samples, success "
        f"{manifest['metrics']['success_rate']:.0%} from the task's start -> {out}"
    )
