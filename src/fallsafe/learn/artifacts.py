"""Policy artifacts and checkpoints: written atomically, read with clear errors.

A shipped policy is a folder holding `policy.zip` (Stable-Baselines3) and `manifest.json`
(task id, config, seed, training steps, wall time, library versions, metrics). A
checkpoint is a folder `checkpoint/` beside it holding the model, the training state the
method needs to resume (a JSON document), and nothing half written: each file goes to a
temporary name first and is renamed into place.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from fallsafe.errors import FallsafeError
from fallsafe.files import write_json


def versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import numpy
    import stable_baselines3
    import torch

    import fallsafe

    found = {
        "fallsafe": fallsafe.__version__,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": numpy.__version__,
    }
    commit = source_commit()
    return found | {"fallsafe_commit": commit} if commit else found


def source_commit() -> str | None:
    """The git commit fallsafe runs from (with '+changes' when the tree differs from it),
    for an install from a checkout; None otherwise. The version alone does not name the
    code a run was made with between releases."""
    import subprocess

    root = Path(__file__).resolve().parents[3]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True
        )
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "src"],
            capture_output=True,
            text=True,
        )
    except OSError:
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def check_out_folder(path: Path) -> None:
    """Refuse, before any work, an output folder that cannot be written: a file, a folder
    under a file, or one whose nearest existing parent is not writable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FallsafeError(f"output folder '{path}' is a file: expected a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise FallsafeError(f"output folder '{path}' lies under the file '{existing}'")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise FallsafeError(f"output folder '{path}': '{existing}' is not writable")


def save_model(model, path: Path) -> None:
    """SB3 model to `path` (a .zip) through a temporary file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)


def save_checkpoint(
    folder: Path,
    model,
    state: dict[str, Any],
    extra: Mapping[str, Callable[[Path], None]] | None = None,
) -> None:
    """Model and state into `folder`, replacing the previous checkpoint only when complete.

    `extra` maps file names to writers (called with the file's path) for what else a
    method must keep (an error function, say)."""
    staging = folder.with_name(f".{folder.name}.staging")
    if staging.exists():
        shutil.rmtree(staging)
    save_model(model, staging / "model.zip")
    for name, writer in (extra or {}).items():
        writer(staging / name)
    write_json(staging / "state.json", state)
    old = folder.with_name(f".{folder.name}.old")
    if old.exists() and folder.exists():
        shutil.rmtree(old)  # left by a crash after an earlier swap
    if folder.exists():
        os.replace(folder, old)
    os.replace(staging, folder)
    if old.exists():
        shutil.rmtree(old)


def _complete(folder: Path) -> bool:
    return (folder / "model.zip").is_file() and (folder / "state.json").is_file()


def checkpoint_exists(folder: Path) -> bool:
    """A checkpoint, or the previous one that a crash mid-swap left behind."""
    return folder.exists() or _complete(folder.with_name(f".{folder.name}.old"))


# Run folders this process holds, by resolved path: a lock is taken once per process and
# kept until it ends, so one process may train and then resume in the same folder.
_HELD_LOCKS: dict[Path, Any] = {}
LOCK_FILE = ".lock"


def lock_run_folder(out: Path) -> None:
    """Hold `out` for this process; refuse (one line) if another process holds it."""
    from filelock import FileLock, Timeout

    out = Path(out)
    key = out.resolve()
    if key in _HELD_LOCKS:
        return
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(out / LOCK_FILE))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise FallsafeError(
            f"'{out}' is in use by another run; wait for it to end or choose another --out"
        ) from None
    _HELD_LOCKS[key] = (out, lock, created)


def held_run_folders() -> list[Path]:
    """The run folders this process holds (`lock_run_folder`), as given."""
    return [path for path, _, _ in _HELD_LOCKS.values()]


def release_run_folders() -> None:
    """Let go of every run folder this process holds; one it created and left holding
    nothing but its lock (a run refused before any work) is removed."""
    while _HELD_LOCKS:
        _, (out, lock, created) = _HELD_LOCKS.popitem()
        lock.release()
        if created and [p.name for p in out.iterdir()] == [LOCK_FILE]:
            (out / LOCK_FILE).unlink()
            out.rmdir()


def run_checkpoint(out: Path, resume: bool) -> Path:
    """The checkpoint folder of the run folder `out`, checked against `--resume`: a run
    does not overwrite an earlier run's checkpoint, and a resume needs one. The folder is
    locked for this process (`lock_run_folder`)."""
    check_out_folder(Path(out))
    checkpoint = Path(out) / "checkpoint"
    if resume and not checkpoint_exists(checkpoint):
        raise FallsafeError(f"--resume: '{out}' holds no checkpoint to resume")
    lock_run_folder(out)
    if checkpoint.exists() and not resume:
        raise FallsafeError(
            f"'{out}' holds a checkpoint of an earlier run; pass --resume to "
            "continue it, or choose another --out"
        )
    return checkpoint


def load_checkpoint(
    folder: Path,
    algorithm_cls,
    env,
    check_state: Callable[[dict[str, Any]], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The model and state of a checkpoint; `check_state` sees the state (to refuse a
    resume under other settings) before the model is loaded."""
    old = folder.with_name(f".{folder.name}.old")
    if not folder.exists() and _complete(old):
        os.replace(old, folder)  # a crash between the two renames of a save
    model_path, state_path = folder / "model.zip", folder / "state.json"
    if not model_path.is_file() or not state_path.is_file():
        raise FallsafeError(f"checkpoint '{folder}': expected model.zip and state.json in it")
    state = read_checkpoint_state(state_path)
    if check_state is not None:
        check_state(state)
    try:
        model = algorithm_cls.load(model_path, env=env, device="cpu")
    except Exception as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise FallsafeError(f"checkpoint '{folder}': model.zip does not load ({first})") from None
    return model, state


def require_same_config(
    checkpoint: Path,
    saved: Mapping[str, Any] | None,
    config: BaseModel,
    budget: str | None = None,
    machine: Sequence[str] = (),
) -> None:
    """Refuse to resume `checkpoint`, written with the settings `saved`, under other ones.

    Only the field `budget` (such as total_steps) and the `machine` settings (threads,
    processes: how the run uses this machine, not what it computes) may change. The saved
    settings are read through the config class, so a setting it has since dropped passes
    where it names the behaviour that stayed (the class's own before-validator decides)."""
    if not saved:
        raise FallsafeError(f"checkpoint '{checkpoint}' records no config: cannot check a resume")
    try:
        then = type(config)(**saved).model_dump(mode="json")
    except ValidationError as err:
        first = err.errors()[0]
        if first["type"] == "extra_forbidden":
            unknown = sorted(e["loc"][0] for e in err.errors() if e["type"] == "extra_forbidden")
            raise FallsafeError(
                f"checkpoint '{checkpoint}' was made with another config (settings since "
                f"removed: {', '.join(map(str, unknown))}); resume it with the fallsafe "
                "version that wrote it"
            ) from None
        raise FallsafeError(
            f"checkpoint '{checkpoint}' was made with another config (its settings no longer "
            f"validate: {first['msg']})"
        ) from None
    now = config.model_dump(mode="json")
    free = [budget, *machine] if budget is not None else list(machine)
    for key in free:
        then.pop(key, None)
        now.pop(key, None)
    if then != now:
        changed = sorted(k for k in set(then) | set(now) if then.get(k) != now.get(k))
        may = f" (only {', '.join(free)} may change)" if free else ""
        raise FallsafeError(
            f"checkpoint '{checkpoint}' was made with another config (differs in "
            f"{', '.join(changed)}); resume with the same settings{may}"
        )


# What every trained artefact's manifest.json holds, whatever its method adds.
MANIFEST_KEYS = ("method", "config", "seed", "steps", "wall_time_s", "metrics")


class Manifest(BaseModel):
    """What every manifest.json holds (a method adds its own keys)."""

    model_config = ConfigDict(extra="allow")

    method: str
    task: str | None = None
    task_kwargs: dict[str, Any] | None = None
    algorithm: str | None = None
    config: dict[str, Any]
    seed: int | None = Field(None, ge=0)
    steps: int = Field(ge=0)
    wall_time_s: float = Field(ge=0)
    metrics: dict[str, Any]
    versions: dict[str, Any] = Field(default_factory=dict)


class CheckpointState(BaseModel):
    """What every checkpoint's state holds (a method adds its own keys)."""

    model_config = ConfigDict(extra="allow")

    config: dict[str, Any]
    curve: list[dict[str, Any]]
    wall_time_s: float = Field(ge=0)
    iteration: int | None = Field(None, ge=0)
    num_timesteps: int | None = Field(None, ge=0)
    resumed_at: list[float] | None = None


def _read_validated(path: Path, schema: type[BaseModel], what: str) -> dict[str, Any]:
    """The JSON object in `path`, checked against `schema`; one line naming `what` if not."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FallsafeError(f"{what} is corrupt ({err})") from None
    if not isinstance(data, dict):
        raise FallsafeError(f"{what}: expected a JSON object, not {type(data).__name__}")
    try:
        schema.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        key = ".".join(str(part) for part in e["loc"]) or "the file"
        shown = e["type"] != "missing" and len(repr(e["input"])) < 40
        value = f" = {e['input']!r}" if shown else ""
        raise FallsafeError(f"{what}: {key}{value}: {e['msg']}") from None
    return data


def read_checkpoint_state(path: Path) -> dict[str, Any]:
    """A checkpoint's state file, checked against `CheckpointState`: one line if not."""
    return _read_validated(Path(path), CheckpointState, f"checkpoint '{path}'")


def read_manifest(folder: Path, method: str | None = None) -> dict[str, Any]:
    """The folder's manifest.json, checked against `Manifest` (and its method, if given):
    a missing, unreadable or misshapen file is one line."""
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        expected = f"a {method} run folder" if method else "a run folder"
        raise FallsafeError(f"'{folder}': no manifest.json (expected {expected})")
    data = _read_validated(path, Manifest, f"'{path}'")
    if method is not None and not str(data["method"]).startswith(method):
        raise FallsafeError(f"'{path}': a {data['method']} run; expected a {method} one")
    return data


def write_manifest(
    folder: Path, manifest: dict[str, Any], code: dict[str, str] | None = None
) -> None:
    """manifest.json: the run's `MANIFEST_KEYS`, what its method adds, and the versions
    of the code that ran it (`code`, as `versions()` read them when the run started;
    default: now)."""
    missing = [key for key in MANIFEST_KEYS if key not in manifest]
    if missing:
        raise ValueError(f"manifest for '{folder}' lacks {', '.join(missing)}")
    write_json(folder / "manifest.json", {**manifest, "versions": code or versions()})
