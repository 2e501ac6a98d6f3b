"""`fallsafe train <method>`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from pydantic import BaseModel, ValidationError

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import validation_message
from fallsafe.learn.artifacts import check_out_folder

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


@train_app.command("balance")
def balance(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    problem: str = typer.Option(None, help="postural or stepping [postural]"),
    method: str = typer.Option(None, help="naive, uniform or adaptive [adaptive]"),
    algorithm: str = typer.Option(None, help="ppo or trpo [ppo]"),
    steps: int = typer.Option(None, help="environment steps of training [1000000]"),
    batch: int = typer.Option(None, help="samples per iteration [4096]"),
    envs: int = typer.Option(None, help="copies of the task stepped together [16]"),
    seed: int = typer.Option(None, help="seed [0]"),
    thesis_budget: bool = typer.Option(False, help="TRPO, batch 50000, 1200 iterations"),
    out: Path = typer.Option(None, help="run folder [runs/balance/PROBLEM-METHOD-sSEED]"),
    resume: bool = typer.Option(False, help="continue from the run folder's checkpoint"),
) -> None:
    """Train the residual push-recovery policy of the COMAN-like humanoid (thesis 3.2).

    Writes policy.zip, manifest.json and curve.json (learning curve with the stability
    region measured on one fixed protocol) under --out; checkpoints as it goes.

    Example: fallsafe train balance --problem postural --method adaptive --steps 200000
    """
    from fallsafe.methods.balance import BalanceTraining
    from fallsafe.methods.balance.config import BalanceConfig, thesis_full_budget

    overrides = {
        "problem": problem,
        "method": method,
        "algorithm": algorithm,
        "total_steps": steps,
        "batch": batch,
        "n_envs": envs,
        "seed": seed,
    }
    cfg = _config(BalanceConfig, config, overrides, sets)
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


@train_app.command("falling")
def falling(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    iterations: int = typer.Option(None, help="training iterations [1000]"),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="run folder [runs/falling/mixture-sSEED]"),
    resume: bool = typer.Option(False, help="continue from the run folder's checkpoint"),
) -> None:
    """Train the safe-falling mixture of actor-critics on the abstract model (thesis 3.1).

    Writes policy.pt, manifest.json and curve.json (the policy's mean fall score beside
    the dynamic-programming planner's on fixed initial states) under --out; checkpoints as
    it goes.

    Example: fallsafe train falling --iterations 200
    """
    from fallsafe.methods.falling.config import FallingConfig
    from fallsafe.methods.falling.train import FallingTraining

    cfg = _config(FallingConfig, config, {"iterations": iterations, "seed": seed}, sets)
    out = out or Path("runs/falling") / f"mixture-s{cfg.seed}"
    print(f"training falling (mixture of actor-critics): {cfg.iterations} iterations -> {out}")
    manifest = FallingTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done in {manifest['wall_time_s']:.0f} s: mean fall score {m['policy_mean_reward']:.4f} "
        f"(DP {m['dp_mean_reward']:.4f}), mean largest impulse "
        f"{m['policy_mean_max_impulse']:.3f} N s (DP {m['dp_mean_max_impulse']:.3f})"
    )


@train_app.command("transfer")
def transfer(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    task: str = typer.Option(
        None, help="cartpole, hopper, walker2d, quadruped-in-place or quadruped-walk [cartpole]"
    ),
    method: str = typer.Option(None, help="eap, dr or up [eap]"),
    steps: int = typer.Option(None, help="budget in environment steps [per task]"),
    horizon: int = typer.Option(None, help="EAP: T, steps ahead of the error [5]"),
    error: str = typer.Option(None, help="EAP: projected or full [projected]"),
    observable: str = typer.Option(
        None, help="ablation: comma-separated parameters given as mu [the task's split]"
    ),
    reference: int = typer.Option(None, help="ablation: EAP's reference, the k-th draw"),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="run folder [runs/transfer/TASK-METHOD-sSEED]"),
    resume: bool = typer.Option(False, help="continue from the run folder's checkpoint"),
) -> None:
    """Train a zero-shot transfer policy (thesis chapter 5): error-aware (eap), domain
    randomisation (dr) or universal policy (up), on a task with hidden parameters.

    Writes policy.zip, error_function.pt (eap), curve.json and manifest.json (with the
    returns on unseen testing environments) under --out; checkpoints as it goes.

    Example: fallsafe train transfer --task cartpole --method eap --steps 200000
    """
    from fallsafe.methods.transfer.config import TransferConfig
    from fallsafe.methods.transfer.train import TransferTraining

    overrides = {"task": task, "method": method, "total_steps": steps, "horizon": horizon,
                 "error": error, "seed": seed, "reference": reference,
                 "observable": observable.split(",") if observable else None}  # fmt: skip
    cfg = _config(TransferConfig, config, overrides, sets)
    out = out or Path("runs/transfer") / f"{cfg.task}-{cfg.method}-s{cfg.seed}"
    print(f"training transfer ({cfg.task}, {cfg.method}): {cfg.total_steps} steps -> {out}")
    manifest = TransferTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done in {manifest['wall_time_s']:.0f} s: return on {len(m['test_returns'])} unseen "
        f"environments {m['test_mean_return']:.1f} +/- {m['test_std_return']:.1f} "
        f"(nominal environment {m['nominal_return']:.1f})"
    )


@train_app.command("human-walk")
def human_walk(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    steps: int = typer.Option(None, help="environment steps of training [30000000]"),
    envs: int = typer.Option(None, help="copies of the task stepped together [16]"),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="run folder [runs/human-walk/sSEED]"),
    resume: bool = typer.Option(False, help="continue from the run folder's checkpoint"),
) -> None:
    """Train the human walking policy (PPO, imitation of the reference gait, pushes).

    Hours on 2 cores: run it in the background; it checkpoints every 10 iterations and
    continues with --resume. Writes policy.zip, manifest.json, curve.json and TensorBoard
    logs under --out.

    Example: fallsafe train human-walk --steps 200000 --out runs/human-walk/try
    """
    from fallsafe.methods.assist import WalkingConfig, WalkingTraining

    cfg = _config(WalkingConfig, config, {"total_steps": steps, "n_envs": envs, "seed": seed}, sets)
    out = out or Path("runs/human-walk") / f"s{cfg.seed}"
    print(f"training human-walk: {cfg.total_steps} steps -> {out}")
    manifest = WalkingTraining(cfg, out, resume=resume).run()
    print(
        f"done: {manifest['steps']} steps in {manifest['wall_time_s']:.0f} s; "
        f"walked {manifest['metrics']['mean_seconds_last_5']} s on average -> {out}"
    )


@train_app.command("fall-predictor")
def fall_predictor(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    sensors: str = typer.Option(None, help="imu, encoders or both [both]"),
    device: str = typer.Option(None, help="the device's actuation, 2d or 3d [2d]"),
    samples: int = typer.Option(None, help="training samples [50000]"),
    human_policy: str = typer.Option(None, help="walking policy folder [shipped]"),
    workers: int = typer.Option(None, help="processes for the rollouts [every core]"),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="folder to write [runs/fall-predictor/SENSORS-DEVICE]"),
) -> None:
    """Train the exoskeleton's fall predictor (thesis 4.3): an RBF SVM on the device's own
    sensors, from pushed walks of the human policy labelled by whether they fall.

    Writes predictor.skops (the scikit-learn pipeline, no pickle) and predictor.json (its
    design, data and metrics: cross-validated accuracy, accuracy on unseen bodies,
    precision and recall for falls, lead time, false alarms) under --out.

    Example: fallsafe train fall-predictor --sensors both --samples 5000 --out runs/fp
    """
    from fallsafe.methods.assist.predictor import PredictorConfig, train_predictor

    cfg = _config(
        PredictorConfig,
        config,
        {
            "sensors": sensors,
            "actuation": device,
            "samples": samples,
            "human_policy": human_policy,
            "workers": workers,
            "seed": seed,
        },
        sets,
    )
    out = out or Path("runs/fall-predictor") / f"{cfg.sensors}-{cfg.actuation}"
    check_out_folder(out)
    print(f"training the fall predictor: {cfg.samples} samples, {cfg.sensors}-{cfg.actuation}")
    card = train_predictor(cfg, out)
    m = card["metrics"]
    lead = m["lead_time"]["median_lead_time_s"]
    print(
        f"done in {card['wall_time_s']:.0f} s: {m['cv_accuracy']:.1%} "
        f"cross-validated accuracy, {m['unseen_bodies']['accuracy']:.1%} on unseen bodies, "
        f"median lead time {'-' if lead is None else f'{lead:.2f} s'}, "
        f"{m['false_alarms']['alarms_per_minute']:.1f} false alarms per minute -> {out}"
    )


@train_app.command("recovery")
def recovery(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    device: str = typer.Option(None, help="the device's actuation, 2d or 3d [2d]"),
    sensors: str = typer.Option(None, help="imu, encoders or both [both]"),
    steps: int = typer.Option(None, help="environment steps of training [1000000]"),
    predictor: str = typer.Option(None, help="fall predictor folder: train switched by it"),
    human_policy: str = typer.Option(None, help="walking policy folder [shipped]"),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="run folder [runs/recovery/SENSORS-DEVICE-sSEED]"),
    resume: bool = typer.Option(False, help="continue from the run folder's checkpoint"),
) -> None:
    """Train the exoskeleton's recovery policy (thesis 4.3): PPO on the device's own
    sensors, hip torques added while the human policy walks, pushes from every direction.

    Checkpoints every 10 iterations and continues with --resume; progress on the console
    and in TensorBoard (<out>/tensorboard). Writes policy.zip, curve.json and
    manifest.json under --out.

    Example: fallsafe train recovery --device 2d --sensors both --steps 200000
    """
    from fallsafe.methods.assist.recovery import RecoveryConfig, RecoveryTraining

    overrides = {
        "actuation": device,
        "sensors": sensors,
        "total_steps": steps,
        "human_policy": human_policy,
        "seed": seed,
    }
    if predictor is not None:
        overrides.update(predictor=predictor, switch="predictor")
    cfg = _config(RecoveryConfig, config, overrides, sets)
    out = out or Path("runs/recovery") / f"{cfg.sensors}-{cfg.actuation}-s{cfg.seed}"
    check_out_folder(out)
    print(f"training recovery ({cfg.sensors}-{cfg.actuation}): {cfg.total_steps} steps -> {out}")
    manifest = RecoveryTraining(cfg, out, resume=resume).run()
    m = manifest["metrics"]
    print(
        f"done: {manifest['steps']} steps in {manifest['wall_time_s']:.0f} s; return "
        f"{m['mean_return_last_5']}, fell {m['fell_last_5']} -> {out}"
    )


@train_app.command("relay")
def relay(
    config: Path = typer.Option(None, "--config", help="YAML file of settings"),
    sets: list[str] = typer.Option(None, "--set", help=SET_HELP),
    task: str = typer.Option(None, help="relay task id [fallsafe/CartpoleSwingUp-v0]"),
    method: str = typer.Option(None, help="auto, manual, nr, cl or one [auto]"),
    steps_per_node: int = typer.Option(None, help="PPO steps per training round [150000]"),
    node_rounds: int = typer.Option(
        None, help="rounds per node at most, until it solves its start [4]"
    ),
    max_nodes: int = typer.Option(None, help="nodes at most [10]"),
    chains: int = typer.Option(None, help="auto: 1 or 2 chains [1]"),
    alpha: float = typer.Option(None, help="weight of the parent's value at handover [30]"),
    sequence_from: str = typer.Option(None, help="nr, cl, one: the auto run's folder"),
    switch: str = typer.Option(
        None, help="execution: 'parent' hands over to the parent, 'best' to any node [parent]"
    ),
    seed: int = typer.Option(None, help="seed [0]"),
    out: Path = typer.Option(None, help="run folder [runs/relay/TASK-METHOD-sSEED]"),
    resume: bool = typer.Option(
        False, help="continue from the run folder's checkpoint (with --max-nodes: more nodes)"
    ),
) -> None:
    """Learn a relay graph of policies (thesis 3.3) or one of its baselines.

    Writes graph/ (graph.json, node_K.zip), curve.json (return and success from the
    task's own start against samples) and manifest.json under --out; checkpoints after
    every node and every round of the node in training. A resume may raise --max-nodes:
    a chain that ran out of nodes goes on.

    Example: fallsafe train relay --task fallsafe/CartpoleSwingUp-v0 --method auto
             fallsafe train relay --task fallsafe/HumanoidOffPlane-v0 --method manual
                 --switch best
    """
    from fallsafe.methods.relay import RelayConfig, RelayTraining

    overrides = {
        "task": task,
        "method": method,
        "steps_per_node": steps_per_node,
        "node_rounds": node_rounds,
        "max_nodes": max_nodes,
        "chains": chains,
        "alpha": alpha,
        "sequence_from": sequence_from,
        "switch": switch,
        "seed": seed,
    }
    cfg = _config(RelayConfig, config, overrides, sets)
    name = cfg.task.split("/")[-1].removesuffix("-v0").lower()
    out = out or Path("runs/relay") / f"{name}-{cfg.method}-s{cfg.seed}"
    print(f"training relay {cfg.method} on {cfg.task} -> {out}")
    manifest = RelayTraining(cfg, out, resume=resume).run()
    print(
        f"done: {manifest['nodes']} nodes, {manifest['steps']} samples, success "
        f"{manifest['metrics']['success_rate']:.0%} from the task's start -> {out}"
    )
