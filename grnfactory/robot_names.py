"""The names of the robots in the registry, in one place (grnfactory.robots.registry builds them).

A module of its own, importable without numpy or the robot backends, so that loading a recipe and
``grnfactory --help`` stay light; recipes, the CLI's ``--robot`` option and the registry all read it.
"""

ROBOT_NAMES: tuple[str, ...] = ("panda", "pr2_left", "pr2_right")

#: the two arms of the one PR2 (they share its base; a two-arm problem uses both)
PR2_ARMS: tuple[str, ...] = ("pr2_right", "pr2_left")
