"""Every field of every subcommand's config parses from the command line (no dead flags)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import types
import typing
from collections.abc import Iterator
from typing import Any

import pytest

from training.cli import SUBCOMMANDS, parse


def _leaves(cls: type, prefix: str = "") -> Iterator[tuple[str, Any, Any]]:
    """(dotted path, type, default) of every leaf field of a nested config dataclass."""
    hints = typing.get_type_hints(cls)
    default_obj = cls()
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        value = getattr(default_obj, f.name)
        if dataclasses.is_dataclass(kind):
            yield from _leaves(kind, f"{prefix}{f.name}.")  # type: ignore[arg-type]
        else:
            yield f"{prefix}{f.name}", kind, value


def _other_value(kind: Any, default: Any) -> tuple[list[str], Any]:
    """Command-line tokens for a value different from ``default``, and that value."""
    origin = typing.get_origin(kind)
    args = typing.get_args(kind)
    if origin is typing.Literal:
        choice = next(a for a in args if a != default)
        return [str(choice)], choice
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        literal = [a for a in inner if typing.get_origin(a) is typing.Literal]
        if literal and len(inner) > 1:  # e.g. bool | Literal["cpp"]: parse the literal arm
            return _other_value(literal[0], default)
        fallback = {int: 0, float: 0.0, str: ""}.get(inner[0], ())
        return _other_value(inner[0], fallback if default is None else default)
    if origin is tuple:
        elem = args[0]
        if typing.get_origin(elem) is typing.Literal:
            choices = typing.get_args(elem)
            values = tuple(choices[::-1][: max(len(choices) - 1, 1)])
            return [str(v) for v in values], values
        n = max(len(default), 2) if args[-1] is Ellipsis else len(args)
        values = tuple(
            elem(3 + i) if elem is int else f"value-{i}" if elem is str else 0.125 * (i + 1)
            for i in range(n)
        )
        return [str(v) for v in values], values
    if kind is bool:
        return [], not default
    if kind is int:
        return [str(default + 7)], default + 7
    if kind is float:
        value = default * 2 + 0.5
        return [repr(value)], value
    if kind is str:
        return ["some-value"], "some-value"
    raise AssertionError(f"no test value for {kind!r}")


PREREQUISITES = {
    # IdentifierConfig refuses a field set where it does nothing: give its prerequisite too.
    "identifier.features.precision_null_threshold": ["--identifier.features.precision"],
    "identifier.calibration.components": ["--identifier.calibration.kind", "monotone"],
    # the equal-gain posterior starts from the attractive fits (refused without them)
    "identifier.encoder.motion.equal_gain": ["--identifier.encoder.motion.attractive"],
    "identifier.encoder.motion.equal_gain_prior": [
        "--identifier.encoder.motion.attractive",
        "--identifier.encoder.motion.equal-gain",
    ],
}


VALUES = {
    # Layer sizes must chain (IdentifierConfig checks them): values that do, unlike 3, 4, 5.
    "identifier.encoder.pre_layers": (["2", "8", "2"], (2, 8, 2)),
    "identifier.encoder.post_layers": (["2", "8", "2"], (2, 8, 2)),
    "identifier.encoder.head_layers": (["1", "4", "1"], (1, 4, 1)),
    # train-gaussian's default identifier (IdentifierConfig.formation()) has 4 features.
    "train-gaussian:identifier.encoder.pre_layers": (["2", "8", "4"], (2, 8, 4)),
    "train-gaussian:identifier.encoder.post_layers": (["4", "8", "4"], (4, 8, 4)),
    # the contact margin is 0 (off) or > 1 (a multiple of the smallest distance), not 0.5
    "identifier.encoder.motion.contact_margin": (["1.1"], 1.1),
}


def _cases() -> Iterator[tuple[str, str, Any, Any]]:
    for name, cls in SUBCOMMANDS.items():
        for path, kind, default in _leaves(cls):
            yield name, path, kind, default


@pytest.mark.parametrize(("command", "path", "kind", "default"), list(_cases()))
def test_every_field_parses(
    command: str, path: str, kind: Any, default: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    tokens, expected = (
        VALUES.get(f"{command}:{path}") or VALUES.get(path) or _other_value(kind, default)
    )
    flag = "--" + path.replace("_", "-")
    if kind is bool:
        head, _, last = flag.rpartition(".")
        flag = (
            flag
            if expected
            else (f"{head}.no-{last}" if head else "--no-" + flag.removeprefix("--"))
        )
    try:
        cfg = parse([command, *PREREQUISITES.get(path, []), flag, *tokens])
    except SystemExit:
        # A change that does nothing alone is refused at construction (a config rule): the
        # refusal must name the field.
        err = " ".join(capsys.readouterr().err.replace("│", " ").split())  # tyro wraps lines
        assert "does nothing" in err and path.rsplit(".", 1)[-1] in err, err
        return
    value: Any = cfg
    for part in path.split("."):
        value = getattr(value, part)
    assert value == expected
    assert value != default


def test_help_lists_every_field() -> None:
    for name, cls in SUBCOMMANDS.items():
        out = subprocess.run(
            [sys.executable, "-m", "training.cli", name, "--help"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for path, _, _ in _leaves(cls):
            assert "--" + path.replace("_", "-") in out, f"{name} --help misses {path}"


def test_unknown_flag_is_rejected() -> None:
    with pytest.raises(SystemExit) as exc:
        parse(["train", "--no-such-flag", "1"])
    assert exc.value.code != 0
