"""Certified joint segments: is EVERY configuration between two checked states collision-free?

labels.md, "Between checked states": for a joint step dq, no point of link k moves further than
B_k = sum_j |dq_j| r_jk, where r_jk bounds the distance from joint j's axis to link k's geometry
(prismatic joints: r_jk = 1). Two bounds are used, the tighter per joint and link:

- configuration-independent (:func:`link_radii`): the distance from joint j's origin (on its axis)
  to the origin of link k's moving frame, bounded by the sum of the frame-to-frame distances along
  the chain (exact per link; maximised over the prismatic range), plus the farthest point of link
  k's collision spheres from that frame (the spheres cover the collision triangles,
  robots/collision.py);
- configuration-dependent (:func:`body_radii`): the distance from joint j's axis at the segment's
  midpoint to the centre of link k's bounding ball, plus the ball's radius, plus how far the joints
  between j and link k can move it within the segment.

A segment [qa, qb] is checked at its midpoint with every link grown by B_k / 2 (every state of the
segment is within dq / 2 of the midpoint, joint by joint): spheres grown by the pad, triangles
tested against boxes grown by the pad (the kernel's ``pad``), the attached box grown likewise. A
free verdict certifies the whole segment. Otherwise the segment is split at the midpoint, which is
checked exactly; the result per segment is:

- ``FREE``: every sub-segment certified;
- ``COLLIDES``: a sampled state (an endpoint or a midpoint) is in collision: proven;
- ``UNCERTAIN``: neither, once a sub-segment's largest joint step is below ``min_step``.
"""

from __future__ import annotations

import dataclasses
import functools
from enum import IntEnum

import numpy as np

from grnfactory.robots.collision import Attachment, CollisionWorld, Pads, sphere_model
from grnfactory.robots.robot import Robot

#: Smallest sub-segment (largest per-joint step, rad or m) before a segment is called UNCERTAIN.
MIN_STEP = 2e-4
#: certify_path's longest piece (rad or m, max norm): longer segments are cut into equal pieces
PATH_PIECE = 0.05
_ROUND = 1e-9  # relative and absolute margin on every pad (rounding of the bound itself)


class Segment(IntEnum):
    """Verdict on one joint segment."""

    FREE = 0
    COLLIDES = 1
    UNCERTAIN = 2


def _frame_hops(robot: Robot) -> np.ndarray:
    """[dof] max distance between the origin of moving frame k and that of its parent frame (m)."""
    tree = robot.tree
    hops = np.zeros(robot.dof)
    for k, name in enumerate(tree.planning_joints):
        off = tree.joint_offset[k]
        joint = tree.model.joints[name]
        if joint.type == "prismatic":
            axis = np.asarray(joint.axis, dtype=np.float64)
            ends = [off[:3, 3] + off[:3, :3] @ (axis * v) for v in (robot.lower[k], robot.upper[k])]
            hops[k] = max(float(np.linalg.norm(e)) for e in ends)  # |t + d a| is convex in d
        else:
            hops[k] = float(np.linalg.norm(off[:3, 3]))
    return hops


def _ancestors(robot: Robot, frame: int) -> np.ndarray:
    """[dof] bool: the planning joints that move moving frame ``frame`` (dof = the root: none)."""
    out = np.zeros(robot.dof, dtype=bool)
    f = frame
    while 0 <= f < robot.dof:
        out[f] = True
        f = int(robot.tree.joint_parent_frame[f])
    return out


def _chain_radii(robot: Robot, frame: int, reach: float) -> np.ndarray:
    """[dof] r_j for a rigid body hanging from moving ``frame`` whose points lie within ``reach``
    of that frame's origin: a bound on the speed of any of its points per unit joint-j speed."""
    tree = robot.tree
    hops = _frame_hops(robot)
    r = np.zeros(robot.dof)
    dist = reach  # bound on |p - o_f| for the current frame f of the chain
    f = frame
    while 0 <= f < robot.dof:
        prismatic = tree.model.joints[tree.planning_joints[f]].type == "prismatic"
        r[f] = 1.0 if prismatic else dist
        dist += hops[f]  # |p - o_parent| <= |p - o_f| + |o_f - o_parent|
        f = int(tree.joint_parent_frame[f])
    return r


@functools.cache
def link_ancestors(robot: Robot) -> np.ndarray:
    """[dof, L] bool: joint j moves collision link k of ``sphere_model(robot)``."""
    m = sphere_model(robot)
    return np.stack([_ancestors(robot, int(f)) for f in m.l_frame], axis=1).reshape(robot.dof, len(m.links))


@functools.cache
def pair_radii(robot: Robot) -> np.ndarray:
    """[dof, P] per self-collision pair (i, k): r_ji for the joints that move i but not k, plus
    r_jk for those moving k but not i. A joint moving both turns (or shifts) them rigidly together,
    which leaves every distance between them unchanged, so only these joints can shrink it."""
    m = sphere_model(robot)
    R, A = link_radii(robot), link_ancestors(robot)
    i, k = m.pairs[:, 0], m.pairs[:, 1]
    return R[:, i] * ~A[:, k] + R[:, k] * ~A[:, i]


@functools.cache
def link_radii(robot: Robot) -> np.ndarray:
    """[dof, L] r_jk for the collision links of ``sphere_model(robot)`` (m per rad; 1 for prismatic)."""
    m = sphere_model(robot)
    out = np.zeros((robot.dof, len(m.links)))
    for i in range(len(m.links)):
        s = slice(m.l_first[i], m.l_first[i] + m.l_count[i])
        reach = float(np.max(np.linalg.norm(m.s_local[s], axis=1) + m.s_rad[s])) if m.l_count[i] else 0.0
        out[:, i] = _chain_radii(robot, int(m.l_frame[i]), reach)
    return out


def _attached_body(robot: Robot, att: Attachment) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(moving frame of the TCP link, the held box's pose in it [4,4], its half extents [3], its
    configuration-independent radii [dof]: its corners' reach from that frame's origin)."""
    tree = robot.tree
    li = tree.link_index[robot.gripper.tcp_link]
    frame_T_box = tree.link_offset[li] @ robot.gripper.tcp_offset @ att.tcp_T_box
    h = np.asarray(att.half_extents, dtype=np.float64)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    pts = corners @ frame_T_box[:3, :3].T + frame_T_box[:3, 3]
    frame = int(tree.link_frame[li])
    return frame, frame_T_box, h, _chain_radii(robot, frame, float(np.max(np.linalg.norm(pts, axis=1))))


def attached_radii(robot: Robot, att: Attachment) -> tuple[np.ndarray, np.ndarray]:
    """([dof] r_j of the box held at the TCP (its corners' reach from the TCP link's moving frame),
    [dof, L] the same per arm link for the box-vs-link distance, as in :func:`pair_radii`)."""
    frame, _, _, r_att = _attached_body(robot, att)
    anc = _ancestors(robot, frame)
    R, A = link_radii(robot), link_ancestors(robot)
    return r_att, r_att[:, None] * ~A + R * ~anc[:, None]


def _grow(x: np.ndarray) -> np.ndarray:
    return x * (1.0 + _ROUND) + _ROUND


def body_radii(
    robot: Robot, F: np.ndarray, h: np.ndarray, frame: int, centre: np.ndarray, rad: float, cap: np.ndarray
) -> np.ndarray:
    """[n, dof] configuration-dependent r_j of a rigid body hanging from moving ``frame`` whose
    points lie within ``rad`` of ``centre`` (frame coordinates), for segments whose midpoints have
    the moving frames F [n, dof+1, 4, 4] and whose half joint steps are h [n, dof].

    Every state of a segment lies in the box |q_i - mid_i| <= h_i. Over that box the distance of a
    body point from joint j's axis depends only on the joints between j and the body (the joints
    before j move both together), and going from their midpoint values to any in the box, one at a
    time, moves the point by at most sum_{i distal to j} h_i r_i (r_i a bound over the box, by
    induction from the body's end of the chain). So r_j = min(cap_j, dist(centre, axis_j) at the
    midpoint + rad + sum_{i distal to j} h_i r_i) bounds the point's speed per unit of joint j over
    the whole box; a prismatic joint moves every point by its own step: r_j = 1. Going from the
    midpoint to any state of the box one joint at a time then moves the point by at most
    sum_j h_j r_j, the body's pad.
    ``cap`` [dof] is the body's configuration-independent bound (:func:`_chain_radii`)."""
    tree = robot.tree
    n = len(h)
    out = np.zeros((n, robot.dof))
    if not 0 <= frame < robot.dof:
        return out
    c = F[:, frame, :3, :3] @ np.asarray(centre, dtype=np.float64) + F[:, frame, :3, 3]
    distal = np.zeros(n)
    j = frame
    while j >= 0:
        if tree._prismatic[j]:
            out[:, j] = 1.0
        else:
            u = F[:, j, :3, :3] @ tree._axes_arr[j]
            dist = np.linalg.norm(np.cross(c - F[:, j, :3, 3], u), axis=1) / np.linalg.norm(u, axis=1)
            out[:, j] = np.minimum(cap[j], dist + rad + distal)
        distal = distal + h[:, j] * out[:, j]
        j = int(tree.joint_parent_frame[j])
    return out


def segment_pads(robot: Robot, dq: np.ndarray, att: Attachment | None = None, mid: np.ndarray | None = None) -> Pads:
    """Midpoint pads (m) of segments with joint steps dq [M, dof]: half the motion bound of each
    link, pair and held box (every state of a segment is within dq / 2 of its midpoint, joint by
    joint). With the midpoints ``mid`` [M, dof] the radii are configuration-dependent
    (:func:`body_radii`, what certification uses); without them the configuration-independent
    bounds (:func:`link_radii`, :func:`pair_radii`, :func:`attached_radii`)."""
    a = 0.5 * np.abs(np.asarray(dq, dtype=np.float64))
    if mid is None:
        if att is None:
            return Pads(_grow(a @ link_radii(robot)), _grow(a @ pair_radii(robot)))
        r_att, r_att_links = attached_radii(robot, att)
        return Pads(
            _grow(a @ link_radii(robot)), _grow(a @ pair_radii(robot)), _grow(a @ r_att), _grow(a @ r_att_links)
        )
    m = sphere_model(robot)
    F = robot.tree.frames(np.asarray(mid, dtype=np.float64))
    R, A = link_radii(robot), link_ancestors(robot)
    rho = np.stack(
        [body_radii(robot, F, a, int(m.l_frame[k]), m.l_bc[k], float(m.l_br[k]), R[:, k]) for k in range(len(m.links))],
        axis=2,
    )  # [M, dof, L]
    i, k = m.pairs[:, 0], m.pairs[:, 1]
    links = np.einsum("mj,mjl->ml", a, rho)
    # a joint moving both links of a pair turns (or shifts) them together: its terms drop out
    common = np.einsum("mj,mjp->mp", a, (rho[:, :, i] + rho[:, :, k]) * (A[:, i] & A[:, k])[None])
    pairs = links[:, i] + links[:, k] - common
    unmoved = ~A
    if att is None:
        return Pads(_grow(links), _grow(pairs))
    frame, frame_T_box, h, cap = _attached_body(robot, att)
    r = body_radii(robot, F, a, frame, frame_T_box[:3, 3], float(np.linalg.norm(h)), cap)
    att_unmoved = ~_ancestors(robot, frame)
    box_links = np.einsum("mj,mjl->ml", a, r[:, :, None] * unmoved[None] + rho * att_unmoved[None, :, None])
    return Pads(_grow(links), _grow(pairs), _grow(np.einsum("mj,mj->m", a, r)), _grow(box_links))


def certify_segments(
    world: CollisionWorld,
    qa: np.ndarray,
    qb: np.ndarray,
    allow_touch: str | None = None,
    attached: Attachment | None = None,
    min_step: float = MIN_STEP,
    endpoints_checked: bool = False,
) -> np.ndarray:
    """Verdicts [M] (Segment values, int8) of the joint segments qa[i] -> qb[i] ([M, dof] each).

    ``endpoints_checked``: the caller already knows every endpoint is collision-free under the same
    rules (saves one exact batch); otherwise the endpoints are checked first.
    """
    return certify_checks(world, qa, qb, allow_touch, attached, min_step, endpoints_checked)[0]


class _CheckCounter:
    """A world wrapper that counts the configurations ``collides`` checks."""

    def __init__(self, world) -> None:
        self._w, self.robot, self.n = world, world.robot, 0

    def collides(self, q: np.ndarray, **kw) -> np.ndarray:
        self.n += len(np.atleast_2d(q))
        return self._w.collides(q, **kw)


def certify_checks(
    world,
    qa: np.ndarray,
    qb: np.ndarray,
    allow_touch: str | None = None,
    attached: Attachment | None = None,
    min_step: float = MIN_STEP,
    endpoints_checked: bool = False,
) -> tuple[np.ndarray, int]:
    """(:func:`certify_segments`' verdicts, the number of configurations checked). A world with a
    ``certify`` method (CollisionWorld: the one-call kernel, :func:`certify_kernel`; a wrapper
    that charges the checks to a budget) decides through it; any other world (anything with
    ``robot`` and ``collides``) through :func:`certify_segments_reference` (the same verdicts)."""
    fast = getattr(world, "certify", None)
    if fast is not None:
        kw = {"allow_touch": allow_touch, "attached": attached, "min_step": min_step}
        return fast(qa, qb, endpoints_checked=endpoints_checked, **kw)
    counter = _CheckCounter(world)
    v = certify_segments_reference(counter, qa, qb, allow_touch, attached, min_step, endpoints_checked)
    return v, counter.n


def certify_kernel(
    world: CollisionWorld,
    qa: np.ndarray,
    qb: np.ndarray,
    allow_touch: str | None = None,
    attached: Attachment | None = None,
    min_step: float = MIN_STEP,
    endpoints_checked: bool = False,
) -> tuple[np.ndarray, int]:
    """(verdicts [M] int8, configurations checked): :func:`certify_segments_reference` in one numba
    call (robots._certify_kernel): the same rounds, pads, verdicts and check count."""
    from grnfactory.robots._certify_kernel import certify

    qa = np.ascontiguousarray(np.atleast_2d(np.asarray(qa, dtype=np.float64)))
    qb = np.ascontiguousarray(np.atleast_2d(np.asarray(qb, dtype=np.float64)))
    out = np.zeros(len(qa), dtype=np.int8)
    if len(qa) == 0:
        return out, 0
    fk, geom, boxes, no_att, base_radii = _kernel_args(world)
    if attached is None:
        has_att, att, radii = False, no_att, base_radii
    else:
        has_att, att, radii = True, *_attached_kernel_args(world, attached)
    allowed = world._allowed_for(allow_touch)
    n = certify(
        qa, qb, bool(endpoints_checked), float(min_step), fk, geom, allowed, boxes, world.narrow_phase, has_att, att,
        radii, out,
    )  # fmt: skip
    return out, int(n)


def _attached_kernel_args(world: CollisionWorld, attached: Attachment) -> tuple[tuple, tuple]:
    """(the kernel's held-box tuple, its radii tuple) for ``attached``, cached by its content (the
    straight search and the lift checks build equal attachments for every segment of a candidate)."""
    cache = world._certify_att
    key = _attachment_key(attached)
    hit = cache.get(key)
    if hit is not None:
        return hit
    base_radii = _kernel_args(world)[4]
    a = world.attached_args(attached)
    frame, _, _, r_att = _attached_body(world.robot, attached)
    att = (a.tcp_frame, a.frame_T_box, a.half_extents, a.ignore, world._arm_links)
    unmoved = (~_ancestors(world.robot, frame)).astype(np.float64)
    radii = (base_radii[0], base_radii[1], np.ascontiguousarray(r_att), unmoved, *base_radii[4:])
    if len(cache) > 64:
        cache.clear()
    cache[key] = (att, radii)
    return att, radii


def _attachment_key(att: Attachment) -> tuple:
    """A hashable key of an Attachment's content (pose, half extents, ignored ids)."""
    return (
        np.asarray(att.tcp_T_box, dtype=np.float64).tobytes(),
        np.asarray(att.half_extents, dtype=np.float64).tobytes(),
        tuple(att.ignore),
    )


def _pair_terms(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The joints that move both links of each self-collision pair, in CSR form (ptr [P+1], joint
    [E]): a pair's pad is the sum of its two link pads less these joints' terms (they turn or shift
    the two links together, which leaves their distance unchanged)."""
    m = sphere_model(robot)
    A = link_ancestors(robot)
    ptr: list[int] = [0]
    js: list[int] = []
    for i, k in m.pairs:
        js.extend(int(j) for j in np.flatnonzero(A[:, i] & A[:, k]))
        ptr.append(len(js))
    return np.array(ptr, dtype=np.int64), np.array(js, dtype=np.int64)


def _kernel_args(world: CollisionWorld) -> tuple:
    """The kernel's fixed tuples for ``world`` (robots._certify_kernel), built once per world."""
    if world._certify_args is not None:
        return world._certify_args
    robot, m = world.robot, world.model
    tree = robot.tree
    fk = (tree._prismatic, tree._axes_arr, tree.joint_offset, tree.joint_parent_frame)
    g = m.geometry
    geom = tuple(np.ascontiguousarray(getattr(g, f.name)) for f in dataclasses.fields(g))
    boxes = (world.box_c, world.box_R, world.box_h)
    no_att = (0, np.eye(4), np.zeros(3), np.zeros(len(world.object_ids), dtype=np.bool_), np.zeros(0, dtype=np.int64))
    unmoved = np.ascontiguousarray((~link_ancestors(robot)).astype(np.float64))
    radii = (
        np.ascontiguousarray(link_radii(robot)),
        unmoved,
        np.zeros(robot.dof),
        np.zeros(robot.dof),
        *_pair_terms(robot),
    )
    out = (
        tuple(np.ascontiguousarray(x) for x in fk),
        geom,
        tuple(np.ascontiguousarray(x) for x in boxes),
        no_att,
        radii,
    )
    world._certify_args = out
    return out


def certify_segments_reference(
    world: CollisionWorld | _CheckCounter,
    qa: np.ndarray,
    qb: np.ndarray,
    allow_touch: str | None = None,
    attached: Attachment | None = None,
    min_step: float = MIN_STEP,
    endpoints_checked: bool = False,
) -> np.ndarray:
    """:func:`certify_segments` by ``world.collides`` batches in Python (the definition the kernel
    follows; used for worlds without a ``certify`` method and by the kernel's tests)."""
    qa = np.atleast_2d(np.asarray(qa, dtype=np.float64))
    qb = np.atleast_2d(np.asarray(qb, dtype=np.float64))
    m = len(qa)
    out = np.full(m, Segment.FREE, dtype=np.int8)
    if m == 0:
        return out
    robot = world.robot

    def hits(q: np.ndarray, pads: Pads | None = None) -> np.ndarray:
        return np.asarray(world.collides(q, attached=attached, allow_touch=allow_touch, pads=pads), dtype=bool)

    if not endpoints_checked:
        bad = hits(np.concatenate([qa, qb]))
        out[bad[:m] | bad[m:]] = Segment.COLLIDES
    seg = np.flatnonzero(out == Segment.FREE)
    a, b = qa[seg], qb[seg]
    while len(seg):
        dq = b - a
        mid = 0.5 * (a + b)
        hit = hits(mid, segment_pads(robot, dq, attached, mid))
        hit &= out[seg] != Segment.COLLIDES  # a segment proven colliding needs no more work
        if not hit.any():
            break
        seg, a, b, mid, dq = seg[hit], a[hit], b[hit], mid[hit], dq[hit]
        small = np.max(np.abs(dq), axis=1) <= min_step
        out[seg[small]] = np.maximum(out[seg[small]], Segment.UNCERTAIN)
        seg, a, b, mid = seg[~small], a[~small], b[~small], mid[~small]
        if not len(seg):
            break
        coll = hits(mid)
        out[seg[coll]] = Segment.COLLIDES
        keep = ~coll & (out[seg] != Segment.COLLIDES)
        seg, a, b, mid = seg[keep], a[keep], b[keep], mid[keep]
        seg = np.concatenate([seg, seg])
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
    return out


def split_polyline(path: np.ndarray, piece: float) -> np.ndarray:
    """path [S, dof] with each segment cut into the fewest equal pieces of max-norm joint change
    <= ``piece`` (the path's own vertices kept, in order)."""
    n = np.maximum(1, np.ceil(np.max(np.abs(np.diff(path, axis=0)), axis=1) / piece - 1e-12).astype(np.int64))
    if (n == 1).all():
        return path
    rows = [path[:1]]
    for a, b, k in zip(path[:-1], path[1:], n, strict=True):
        t = np.arange(1, k + 1, dtype=np.float64)[:, None] / k
        rows.append(a + t * (b - a))
        rows[-1][-1] = b
    return np.concatenate(rows)


def certify_path(
    world: CollisionWorld,
    path: np.ndarray,
    allow_touch: str | None = None,
    attached: Attachment | None = None,
    min_step: float = MIN_STEP,
    piece: float = PATH_PIECE,
) -> Segment:
    """The verdict of a polyline path [S, dof]: COLLIDES if any segment collides, else UNCERTAIN
    if any is uncertain, else FREE (a single state: its exact check). Segments longer than
    ``piece`` (max-norm joint change) are certified as equal pieces of at most that: a planner's
    long edges would otherwise start the bisection with pads so large that its first rounds
    always hit (and are the costliest checks); every state of the cut path is checked once."""
    path = np.atleast_2d(np.asarray(path, dtype=np.float64))
    if len(path) == 1:
        bad = world.collides(path, allow_touch=allow_touch, attached=attached)[0]
        return Segment.COLLIDES if bad else Segment.FREE
    path = split_polyline(path, piece)
    if np.any(world.collides(path, allow_touch=allow_touch, attached=attached)):
        return Segment.COLLIDES
    v = certify_segments(world, path[:-1], path[1:], allow_touch, attached, min_step, endpoints_checked=True)
    if (v == Segment.COLLIDES).any():
        return Segment.COLLIDES
    return Segment.UNCERTAIN if (v == Segment.UNCERTAIN).any() else Segment.FREE
