"""The ``grnfactory`` command line: thin click commands over the library.

Commands are loaded lazily, so ``grnfactory --help`` imports no heavy backend (pybullet, fcl, ompl,
torch). Each command lives in ``grnfactory/cli/<module>.py`` as a click command named ``command``;
library errors (GrnFactoryError) become one-line messages and exit code 1.
"""

from __future__ import annotations

import importlib

import click

from grnfactory import __version__

#: command name -> (module under grnfactory.cli, one-line help shown by --help)
COMMANDS: dict[str, tuple[str, str]] = {
    # dataset creation
    "recipes": ("recipes", "List the built-in recipes, one line each."),
    "generate": ("generate", "Generate scenes from a recipe into Parquet shards."),
    "show": ("show", "Draw one scene to a PNG."),
    "view": ("view", "One self-contained interactive HTML page: scene, robot, labels, predictions, plans."),
    "validate": ("validate", "Check a dataset: schema, manifest, checksums, scene invariants."),
    # robots and labels
    "robots": ("robots", "List the robots: joints, limits, base frame, home configuration."),
    "annotate": ("annotate", "Label every movable object with a real geometric planner."),
    "verify": ("verify", "Independently re-check stored labels and trajectories."),
    # dataset toolkit
    "stats": ("stats", "Label statistics: a table, JSON and PNG plots."),
    "export": ("export", "Write a dataset in the published GRN layout."),
    "import": ("import_", "Read the published GRN layout into grnfactory shards."),
    "merge": ("merge", "Merge compatible datasets into one."),
    "split": ("split", "Re-split a dataset into train/val/test."),
    # learning
    "train": ("train", "Train GRN (IK, GO, AGF) or a baseline."),
    "eval": ("eval", "Evaluate checkpoints: Action/Grasp/IK F1 and GO MAE."),
    "predict": ("predict", "Predict feasibility and causes for one scene (JSON + PNG)."),
    "models": ("models", "List the trained models shipped with grnfactory (usable by name)."),
    # planning
    "plan": ("plan", "Plan with GRN (paper Alg. 1) or the baseline on a seeded problem."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module = importlib.import_module(f"grnfactory.cli.{COMMANDS[name][0]}")
        return module.command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="grnfactory")
def main() -> None:
    """grnfactory: scenes, planner-made pick-feasibility labels, and the GRN model."""
