"""The robot registry: ``panda``, ``pr2_right``, ``pr2_left``, built from offline URDFs.

Panda: pybullet_data's ``franka_panda/panda.urdf`` (hand + both fingers), fingers frozen fully open
(0.04 m each, 0.08 m between the pads). PR2: example-robot-data's ``pr2_description`` (parsed here;
the ``package://example-robot-data/robots/`` mesh URIs resolve to its installed share directory).
A PR2 arm plans with ``torso_lift_joint`` first and its 7 arm joints; the base is fixed, the head,
the tilting laser and the other arm are frozen at their home values, both grippers fully open.
The model files are located through ``importlib`` / ``sys.path`` only: nothing is imported from
pybullet and nothing is downloaded.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from grnfactory.errors import RobotError
from grnfactory.robot_names import ROBOT_NAMES
from grnfactory.robots.kinematics import KinematicTree
from grnfactory.robots.robot import GraspParams, GripperParams, Robot
from grnfactory.robots.urdf import load_urdf, rpy_to_matrix

#: Panda home: arm folded over its base; every arm/hand mesh point is within 0.28 m (horizontal)
#: of the base axis and between z 0.40 and 0.84 m (objects are placed at radius >= 0.25 m and
#: structures at >= 0.45 m by the built-in recipes). Collision-free (tested with both checkers).
PANDA_HOME = (0.0, -0.96, 0.0, -2.24, 0.0, 1.0, math.pi / 4)
PANDA_FINGER_OPENING = 0.04  # per finger (m); 0.08 m between the pads

#: PR2 home of the planning arm: tucked in front of the torso (close to the standard PR2 "tuck
#: arms" pose), torso at 0.10 m; its meshes stay within |x|, |y| <= 0.35 m, inside the base/torso
#: keep-out volume (|x|, |y| <= 0.36 m) of the PR2 recipes. Collision-free (tested).
PR2_TORSO_HOME = 0.10
PR2_RIGHT_ARM_HOME = (-0.0173, 1.1893, -1.4362, -2.1986, -1.1989, -2.0002, 0.135)
PR2_LEFT_ARM_HOME = (0.0173, 1.1893, 1.4362, -2.1986, 1.1989, -2.0002, -0.135)  # mirror of the right
#: Where the OTHER arm is frozen while one arm plans: shoulder panned back, elbow folded (meshes at
#: x <= 0.09 m, farthest point 0.73 m away at bearing -2.1 rad for the right arm, +2.1 for the
#: left). Not the tuck: a tucked other arm lies under the planning arm's shoulder and would block
#: its shoulder-pan joint over most of its range (FCL distance sweep: free only in [-0.32, 0.24]).
PR2_RIGHT_ARM_STOW = (-2.2, 0.5, -1.0, -2.3, 0.0, -0.3, 0.0)
PR2_LEFT_ARM_STOW = (2.2, 0.5, 1.0, -2.3, 0.0, -0.3, 0.0)
PR2_GRIPPER_OPENING = 0.548  # rad, finger joint fully open
PR2_CONTINUOUS_BOUNDS = (-math.pi, math.pi)


def pybullet_data_dir() -> Path:
    """Directory of the ``pybullet_data`` package (found without importing pybullet)."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or spec.origin is None:
        raise RobotError("the Panda model needs the pybullet package (pybullet_data not found)")
    return Path(spec.origin).parent


def pr2_description_dir() -> Path:
    """example-robot-data's ``robots/pr2_description`` directory."""
    for entry in sys.path:
        p = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / "pr2_description"
        if (p / "urdf" / "pr2.urdf").is_file():
            return p
    raise RobotError("the PR2 model needs the example-robot-data package (pr2_description not found)")


def panda_urdf_path() -> Path:
    return pybullet_data_dir() / "franka_panda" / "panda.urdf"


def pr2_urdf_path() -> Path:
    return pr2_description_dir() / "urdf" / "pr2.urdf"


def _tz(d: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = d
    return T


def _build_panda() -> Robot:
    urdf = panda_urdf_path()
    model = load_urdf(urdf, {"meshes/": urdf.parent / "meshes"})
    joints = tuple(f"panda_joint{i}" for i in range(1, 8))
    tree = KinematicTree(model, joints, {"panda_finger_joint1": PANDA_FINGER_OPENING})
    # The URDF's safety_controller soft limits are the real Franka limits (and the ones geofik
    # enforces: it returns NaN outside them); the <limit> values are wider.
    lower, upper = _soft_limits(urdf, joints)
    gripper = GripperParams(
        max_opening=0.08,
        opening=2 * PANDA_FINGER_OPENING,
        finger_length=0.1122 - 0.066,  # finger tip z (0.0584 + 0.0538) minus the hand mesh top (0.066)
        palm_depth=0.105 - 0.066,
        tcp_link="panda_hand",
        tcp_offset=_tz(0.105),  # = pybullet's panda_grasptarget
        finger_links=("panda_leftfinger", "panda_rightfinger"),
        hand_links=("panda_hand", "panda_leftfinger", "panda_rightfinger"),
    )
    disabled = _panda_disabled_pairs()
    return Robot(
        name="panda",
        joint_names=joints,
        lower=lower,
        upper=upper,
        home=np.array(PANDA_HOME),
        base_frame="panda_link0",
        scene_to_planning_frame=np.eye(4),
        gripper=gripper,
        grasp_params=GraspParams(spacing=0.04, max_per_axis=3, standoff=0.10, depth_margin=0.01),
        tree=tree,
        sphere_file="panda.json",
        ik_backend="geofik",
        self_collision_disabled=disabled,
        static_ground_links=("panda_link0",),
        description="Franka Emika Panda (pybullet_data panda.urdf), hand + fingers frozen open",
    )


def _soft_limits(urdf: Path, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    root = ET.parse(urdf).getroot()
    lim = {}
    for j in root.findall("joint"):
        sc = j.find("safety_controller")
        if sc is not None:
            lim[j.get("name")] = (float(sc.get("soft_lower_limit", "nan")), float(sc.get("soft_upper_limit", "nan")))
    try:
        return np.array([lim[j][0] for j in joints]), np.array([lim[j][1] for j in joints])
    except KeyError as exc:
        raise RobotError(f"{urdf}: joint {exc} has no soft limits") from None


def _panda_disabled_pairs() -> frozenset[frozenset[str]]:
    """Panda link pairs not checked for self-collision: links within two joints of each other in
    the chain (their meshes touch by design), and the hand/fingers among themselves."""
    chain = [f"panda_link{i}" for i in range(8)] + ["panda_hand"]
    pairs = set()
    for i in range(len(chain)):
        for j in range(i + 1, min(i + 3, len(chain))):
            pairs.add(frozenset((chain[i], chain[j])))
    hand = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7", "panda_link6")
    for a in hand:
        for b in hand:
            if a != b:
                pairs.add(frozenset((a, b)))
    return frozenset(pairs)


#: Pairs the SRDF leaves enabled that the exact mesh checker never found in collision over random
#: in-limit configurations (the SRDF's own "Never" criterion), disabled here as well.
PR2_EXTRA_DISABLED = (("r_shoulder_pan_link", "l_shoulder_pan_link"),)


def _pr2_disabled_pairs(srdf: Path) -> frozenset[frozenset[str]]:
    root = ET.parse(srdf).getroot()
    pairs = {frozenset((d.get("link1", ""), d.get("link2", ""))) for d in root.findall("disable_collisions")}
    pairs |= {frozenset(p) for p in PR2_EXTRA_DISABLED}
    return frozenset(pairs)


def pr2_arm_home(side: str) -> tuple[float, ...]:
    """7 arm joint values of the home pose of ``side`` ("right" or "left")."""
    return PR2_RIGHT_ARM_HOME if side == "right" else PR2_LEFT_ARM_HOME


PR2_ARM_JOINTS = (
    "shoulder_pan",
    "shoulder_lift",
    "upper_arm_roll",
    "elbow_flex",
    "forearm_roll",
    "wrist_flex",
    "wrist_roll",
)


def _build_pr2(side: str) -> Robot:
    desc = pr2_description_dir()
    model = load_urdf(desc / "urdf" / "pr2.urdf", {"example-robot-data/robots/": desc.parent})
    p = side[0]
    other = "l" if p == "r" else "r"
    arm = tuple(f"{p}_{j}_joint" for j in PR2_ARM_JOINTS)
    joints = ("torso_lift_joint",) + arm
    stow = PR2_LEFT_ARM_STOW if other == "l" else PR2_RIGHT_ARM_STOW
    frozen = {f"{other}_{j}_joint": v for j, v in zip(PR2_ARM_JOINTS, stow)}
    frozen[f"{p}_gripper_l_finger_joint"] = PR2_GRIPPER_OPENING
    frozen[f"{other}_gripper_l_finger_joint"] = PR2_GRIPPER_OPENING
    tree = KinematicTree(model, joints, frozen)
    lower, upper = [], []
    for j in joints:
        J = model.joints[j]
        if J.type == "continuous":
            lower.append(PR2_CONTINUOUS_BOUNDS[0])
            upper.append(PR2_CONTINUOUS_BOUNDS[1])
        else:
            lower.append(math.nan if J.lower is None else J.lower)
            upper.append(math.nan if J.upper is None else J.upper)
    # planning frame: this arm's shoulder-pan joint origin at torso 0, axes of base_footprint
    T_sh = np.eye(4)
    T_sh[:3, 3] = (
        model.joints["base_footprint_joint"].origin[:3, 3]
        + model.joints["torso_lift_joint"].origin[:3, 3]
        + model.joints[f"{p}_shoulder_pan_joint"].origin[:3, 3]
    )
    tcp_offset = np.eye(4)
    tcp_offset[:3, :3] = rpy_to_matrix(0.0, math.pi / 2, 0.0)  # z_tcp = x_tool (approach), y_tcp = y_tool
    gripper = GripperParams(
        max_opening=0.09,
        opening=0.09,
        finger_length=0.18 - 0.125,  # tool frame (0.18) minus the palm mesh front (0.125), in the palm frame
        palm_depth=0.18 - 0.125,
        tcp_link=f"{p}_gripper_tool_frame",
        tcp_offset=tcp_offset,
        finger_links=tuple(f"{p}_gripper_{s}_finger{t}_link" for s in "lr" for t in ("", "_tip")),
        hand_links=(f"{p}_gripper_palm_link",)
        + tuple(f"{p}_gripper_{s}_finger{t}_link" for s in "lr" for t in ("", "_tip")),
    )
    home = np.array((PR2_TORSO_HOME,) + pr2_arm_home(side))
    return Robot(
        name=f"pr2_{side}",
        joint_names=joints,
        lower=np.array(lower, dtype=np.float64),
        upper=np.array(upper, dtype=np.float64),
        home=home,
        base_frame="base_footprint",
        scene_to_planning_frame=np.linalg.inv(T_sh),
        gripper=gripper,
        grasp_params=GraspParams(spacing=0.04, max_per_axis=3, standoff=0.10, depth_margin=0.01),
        tree=tree,
        sphere_file="pr2.json",
        ik_backend="pr2-ikfast",
        ik_arm=side,
        self_collision_disabled=_pr2_disabled_pairs(desc / "srdf" / "pr2.srdf"),
        static_ground_links=("base_link",),
        description=f"PR2 {side} arm + torso (example-robot-data pr2_description), base fixed",
    )


@functools.cache
def get_robot(name: str) -> Robot:
    """The robot called ``name`` (cached; treat it as read-only)."""
    if name == "panda":
        return _build_panda()
    if name in ROBOT_NAMES and name.startswith("pr2_"):
        return _build_pr2(name.removeprefix("pr2_"))
    raise RobotError(f"unknown robot {name!r}; known: {', '.join(ROBOT_NAMES)}")


def robot_names() -> list[str]:
    return list(ROBOT_NAMES)
