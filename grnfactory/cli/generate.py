"""``grnfactory generate``: a recipe into Parquet scene shards and a manifest."""

from __future__ import annotations

from pathlib import Path

import click

from grnfactory.cli.common import (
    emit,
    executor_options,
    handle_errors,
    json_option,
    out_option,
    quiet_option,
    seed_option,
    stderr_log,
    workers_option,
)


@click.command("generate")
@click.option(
    "--recipe",
    "recipe_name",
    required=True,
    metavar="NAME|PATH",
    help="A built-in recipe name (see `grnfactory recipes`) or a path to a .toml recipe.",
)
@out_option("Dataset directory (created; a rerun with the same arguments resumes).")
@click.option("--split", type=click.Choice(["train", "val", "test", "all"]), default="all", show_default=True)
@click.option("--scenes", type=click.IntRange(min=1), default=None, help="Scenes per split (default: the recipe's).")
@click.option(
    "--shard-size", type=click.IntRange(min=1), default=None, help="Scenes per shard (default: the recipe's)."
)
@workers_option
@executor_options
@seed_option
@quiet_option
@json_option
@handle_errors
def command(
    recipe_name: str,
    out: Path,
    split: str,
    scenes: int | None,
    shard_size: int | None,
    workers: int,
    executor: str,
    ray_address: str | None,
    seed: int | None,
    quiet: bool,
    as_json: bool,
) -> None:
    """Generate scenes from a recipe into DIR/scenes/<split>/*.parquet; DIR/_manifest.json is written last.

    Rerun after an interruption to resume; a different recipe or seed in the same DIR is refused.

    Example: grnfactory generate --recipe panda-3d-4 --out data/p4 --split test --scenes 1000 --workers 2
    """
    from grnfactory.generate.dataset import generate_dataset
    from grnfactory.recipes import load_recipe

    recipe = load_recipe(recipe_name)
    splits = list(recipe.splits) if split == "all" else [split]
    try:
        m = generate_dataset(
            recipe,
            out,
            splits=splits,
            n_scenes=scenes,
            workers=workers,
            seed=seed,
            shard_size=shard_size,
            progress=not quiet,
            log=stderr_log(quiet),
            executor=executor,
            ray_address=ray_address,
        )
    except KeyboardInterrupt:
        raise click.ClickException("interrupted; finished shards are kept, rerun the same command to resume") from None
    per_split = m.data["counts"]["per_split"]
    counts = ", ".join(f"{s} {n}" for s, n in per_split.items())
    summary = {"out": str(out), "scenes": m.n_scenes, "per_split": per_split, "shards": m.data["counts"]["shards"]}
    emit(summary, f"wrote {m.n_scenes} scenes ({counts}) in {summary['shards']} shards to {out}", as_json)
