"""Shared CLI pieces: error mapping and option decorators written once."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from grnfactory.errors import GrnFactoryError


def handle_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn GrnFactoryError into click's one-line ``Error: …`` and exit code 1."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except GrnFactoryError as exc:
            raise click.ClickException(str(exc)) from None

    return wrapper


def out_option(
    help: str, directory: bool = True, required: bool = True
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--out PATH``: a directory (``directory=True``) or a file the command writes; ``help`` says what."""
    return click.option(
        "--out",
        type=click.Path(file_okay=not directory, dir_okay=directory, path_type=Path),
        required=required,
        help=help,
    )


workers_option = click.option(
    "--workers",
    "-j",
    type=click.IntRange(min=0),
    default=1,
    show_default=True,
    help="Worker processes; 0 runs inline in this process. Output does not depend on it.",
)
seed_option = click.option("--seed", type=int, default=None, help="Override the recipe's seed(s).")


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
