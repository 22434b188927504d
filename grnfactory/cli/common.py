"""Shared CLI pieces written once: error mapping, parameter types and the options every command shares.

Conventions (README "Command-line conventions"): ``-q/--quiet`` on every command silences progress bars
and log lines on stderr (results and errors still print); ``--json`` prints one machine-readable JSON
object on stdout instead of the human summary; a file option given ``-`` means stdout; seeds are
integers in [0, 2**63 - 1]; float options are finite.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from grnfactory.errors import GrnFactoryError
from grnfactory.robot_names import ROBOT_NAMES

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]

#: the largest seed: numpy's SeedSequence takes any non-negative int, but a seed is also stored in
#: Parquet/JSON metadata as int64
MAX_SEED = 2**63 - 1


def handle_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn GrnFactoryError into click's one-line ``Error: …`` and exit code 1."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except GrnFactoryError as exc:
            raise click.ClickException(str(exc)) from None

    return wrapper


class FiniteFloat(click.ParamType):
    """A finite float (NaN and ±inf refused) within optional bounds; ``min_open`` makes ``min`` exclusive."""

    name = "finite float"

    def __init__(self, min: float | None = None, max: float | None = None, min_open: bool = False) -> None:
        self.min, self.max, self.min_open = min, max, min_open

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if self.min is not None and (x < self.min or (self.min_open and x == self.min)):
            self.fail(f"{value} must be {'>' if self.min_open else '>='} {self.min:g}", param, ctx)
        if self.max is not None and x > self.max:
            self.fail(f"{value} must be <= {self.max:g}", param, ctx)
        return x


#: a seed: an integer in [0, 2**63 - 1]
SEED = click.IntRange(0, MAX_SEED)


def seed_param(default: int | None = None, required: bool = False, help: str = "Seed.") -> Decorator:
    """``--seed N`` with N in [0, 2**63 - 1]."""
    return click.option(
        "--seed", type=SEED, default=default, required=required, show_default=default is not None, help=help
    )


def out_option(help: str, directory: bool = True, required: bool = True) -> Decorator:
    """``--out PATH``: a directory (``directory=True``) or a file the command writes; ``help`` says what."""
    return click.option(
        "--out",
        type=click.Path(file_okay=not directory, dir_okay=directory, path_type=Path),
        required=required,
        help=help,
    )


def robot_option(required: bool = True, help: str = "Robot (see `grnfactory robots`).") -> Decorator:
    """``--robot/-r NAME``: one of the registry's robots (grnfactory.robot_names.ROBOT_NAMES)."""
    return click.option("--robot", "-r", type=click.Choice(ROBOT_NAMES), required=required, default=None, help=help)


quiet_option = click.option(
    "--quiet", "-q", is_flag=True, help="No progress bars or log lines on stderr (results and errors still print)."
)
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print one JSON object (the summary; README 'JSON outputs') on stdout."
)

workers_option = click.option(
    "--workers",
    "-j",
    type=click.IntRange(min=0),
    default=1,
    show_default=True,
    help="Worker processes; 0 runs inline in this process. Output does not depend on it.",
)
seed_option = seed_param(help="Override the recipe's seed(s); an integer in [0, 2**63-1].")


def stderr_log(quiet: bool) -> Callable[[str], None]:
    """A log function writing lines to stderr, or nothing when ``quiet``."""
    return (lambda msg: None) if quiet else (lambda msg: click.echo(msg, err=True))


def emit(summary: dict[str, Any], text: str, as_json: bool) -> None:
    """Print the command's result: ``summary`` as one JSON line, or ``text`` for people."""
    if as_json:
        click.echo(json.dumps(summary, sort_keys=True, allow_nan=False, default=str))
    else:
        click.echo(text)


def write_text_or_stdout(path: Path | str, text: str) -> None:
    """Write ``text`` to file ``path``, or to stdout when ``path`` is ``-``."""
    if str(path) == "-":
        click.echo(text, nl=not text.endswith("\n"))
    else:
        Path(path).write_text(text, encoding="utf-8")


def executor_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``--executor local|ray`` and ``--ray-address ADDR`` (see :mod:`grnfactory.executor`)."""
    fn = click.option(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="With --executor ray: join this Ray cluster (host:port, or `auto` for the one this node is in) "
        "and use one worker per CPU of it; default: start a local Ray with --workers CPUs.",
    )(fn)
    return click.option(
        "--executor",
        type=click.Choice(("local", "ray")),
        default="local",
        show_default=True,
        help="Where work units run: local processes, or Ray (pip install 'grnfactory[ray]'). Output does not depend on it.",
    )(fn)
