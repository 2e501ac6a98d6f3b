"""Write the generated parts of docs/: settings tables and the task list.

A docs page marks a table with `<!-- config: module:Class -->` ... `<!-- end config -->`;
this script fills in one row per field: name, type, default, description (the field's own
`description`). `<!-- tasks -->` ... `<!-- end tasks -->` gets every registered
`fallsafe/...` environment: its spaces, its time limit and its own documentation.
`--check` changes nothing and exits 1 if a generated part is out of date.

    python scripts/config_docs.py [--check]
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import re
import sys
import types
import typing
from pathlib import Path

import numpy as np
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

DOCS = Path(__file__).resolve().parent.parent / "docs"
BLOCK = re.compile(r"(<!-- config: ([\w.]+):(\w+) -->\n)(.*?)(<!-- end config -->)", re.S)
TASKS = re.compile(r"(<!-- tasks -->\n)(.*?)(<!-- end tasks -->)", re.S)


def _type(annotation) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type(args[0])
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type(a) for a in args)
    if args:
        return f"{origin.__name__}[{', '.join(_type(a) for a in args)}]"
    return "None" if annotation is type(None) else getattr(annotation, "__name__", str(annotation))


def _default(field) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
    else:
        value = None if field.default is PydanticUndefined else field.default
    if isinstance(value, BaseModel):
        value = value.model_dump()
    return f"`{value!r}`"


def table(model: type[BaseModel]) -> str:
    rows = ["| setting | type | default | what it is |", "|---|---|---|---|"]
    for name, field in model.model_fields.items():
        description = (field.description or "").replace("|", "\\|").replace("\n", " ")
        kind = _type(field.annotation).replace("|", "\\|")
        rows.append(f"| `{name}` | {kind} | {_default(field)} | {description} |")
    return "\n".join(rows) + "\n"


def _space(space) -> str:
    low, high = np.unique(space.low), np.unique(space.high)
    bounds = f" in [{low[0]:g}, {high[0]:g}]" if len(low) == 1 and len(high) == 1 else ""
    return f"Box{tuple(space.shape)} {space.dtype}{bounds}"


def tasks() -> str:
    import warnings

    import gymnasium as gym

    import fallsafe  # noqa: F401  registers the ids

    out = []
    for env_id in sorted(i for i in gym.registry if i.startswith("fallsafe/")):
        spec = gym.spec(env_id)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(env_id).unwrapped
        cls = type(env)
        own = cls.__dict__.get("__doc__")
        doc = inspect.cleandoc(own) if own else inspect.getdoc(inspect.getmodule(cls)) or ""
        if spec.max_episode_steps:
            limit = f"{spec.max_episode_steps} steps (registration)"
        else:
            seconds = getattr(env, "episode_seconds", None)
            steps = getattr(env, "episode_steps", None)
            limit = f"{seconds:g} s (`episode_seconds`)" if seconds else f"{steps} steps"
        out += [
            f"### `{env_id}`",
            "",
            f"`{spec.entry_point}`; observation {_space(env.observation_space)}; action "
            f"{_space(env.action_space)}; control step {getattr(env, 'dt', 0):g} s; "
            f"episode limit {limit}.",
            "",
            doc,
            "",
        ]
    return "\n".join(out)


def render(text: str) -> str:
    def fill(match: re.Match) -> str:
        model = getattr(importlib.import_module(match[2]), match[3])
        return match[1] + table(model) + match[5]

    text = BLOCK.sub(fill, text)
    return TASKS.sub(lambda m: m[1] + tasks() + m[3], text) if TASKS.search(text) else text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="report stale tables only")
    args = parser.parse_args()
    stale = []
    for page in sorted(DOCS.glob("*.md")):
        text = page.read_text()
        new = render(text)
        if new != text:
            stale.append(page.name)
            if not args.check:
                page.write_text(new)
    if stale:
        print(("stale: " if args.check else "updated: ") + ", ".join(stale))
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main())
