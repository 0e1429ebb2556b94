"""The bodies and elements of a MuJoCo world by role, for :mod:`ocl.mjcf.importer`.

Top-level bodies (children of the world body) are classified by the joints in their
subtree: a free joint at the top makes an object (with its welded descendants, which MuJoCo
moves as one rigid body); hinge or slide joints make the world's robot: every body with
one, everything below it and the base link the topmost hangs from (left out; a table the
base is mounted on stays); ball joints or joints inside a free body are not representable,
a mocap body is left out, and a body without joints is part of the static world. Tendons,
equality constraints and actuators are the robot's when everything they refer to is the
robot's, a mocap body's (one that drives the robot's hand, say) or the world's, and then
leave with it; contact pairs and excludes matter only when they touch an object. What is
left is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.mjcf.world import World, count

FREE, BALL, SLIDE, HINGE = 0, 1, 2, 3
"""MuJoCo's joint types (``mjtJoint``)."""


@dataclass
class Bodies:
    """Every top-level body by role: ``objects`` (root -> its welded bodies and whether it
    moves), the robot's ``robots`` (roots) and ``robot_bodies``, the ``static`` bodies
    (the world body included), the ``unsupported`` (element, why, bodies), notes of what
    was ``left_out``, and the ``mocap`` bodies (left out too)."""

    objects: dict[int, tuple[list[int], bool]]
    robots: list[int]
    robot_bodies: set[int]
    static: set[int]
    unsupported: list[tuple[str, str, list[int]]]  # element, why, its bodies
    left_out: list[str]
    mocap: set[int]


def classify(world: World, fixed: set[str]) -> Bodies:
    m = world.model
    root, weld = m.body_rootid, m.body_weldid
    kinds: dict[int, set[int]] = {}
    for j in range(m.njnt):
        kinds.setdefault(int(root[m.jnt_bodyid[j]]), set()).add(int(m.jnt_type[j]))
    flex_roots: dict[int, str] = {}
    for f in range(m.nflex):
        a, n = int(m.flex_vertadr[f]), int(m.flex_vertnum[f])
        for b in m.flex_vertbodyid[a:a + n]:
            if b > 0:
                flex_roots[int(root[b])] = m.flex(f).name or f"flex{f}"
    out = Bodies({}, [], set(), {0}, [], [], set())
    trees: dict[int, list[int]] = {}
    for b in range(1, m.nbody):
        trees.setdefault(int(root[b]), []).append(b)
    for t, subtree in trees.items():
        types = kinds.get(t, set())
        first = int(m.body_jntadr[t])
        name = world.body_name(t)
        if t in flex_roots:
            out.unsupported.append((f"flex {flex_roots[t]!r}", "OCL has no deformable bodies",
                                    subtree))
        elif first >= 0 and m.jnt_type[first] == FREE:
            if types - {FREE} or sum(int(m.body_jntnum[b]) for b in subtree) > 1:
                out.unsupported.append((f"body {name!r}", "a free body with joints inside it "
                                        "(OCL's objects are single rigid bodies)", subtree))
            else:
                out.objects[t] = ([b for b in subtree if weld[b] == t], True)
        elif types & {HINGE, SLIDE}:
            robot = _robot(world, subtree)
            out.robots += [b for b in robot if m.body_parentid[b] not in robot]
            out.robot_bodies.update(robot)
            out.static.update(b for b in subtree if b not in robot)
        elif BALL in types:
            out.unsupported.append((f"body {name!r}", "ball joints (OCL's objects are free "
                                    "rigid bodies)", subtree))
        elif m.body_mocapid[t] >= 0:  # a mocap body drives something (a robot's hand)
            out.left_out.append(f"mocap body {name!r} left out")
            out.mocap.update(subtree)
        elif name in fixed:
            out.objects[t] = (subtree, False)
        else:
            out.static.update(subtree)
    return out


def _robot(world: World, subtree: list[int]) -> set[int]:
    """The robot in a static top-level subtree: every body with a hinge or slide joint,
    everything below it, and the base link each topmost one hangs from (its parent, unless
    that is the world): a table the robot is mounted on stays static."""
    m = world.model
    parent = m.body_parentid
    jointed = {int(m.jnt_bodyid[j]) for j in range(m.njnt)
               if m.jnt_type[j] in (SLIDE, HINGE) and int(m.jnt_bodyid[j]) in set(subtree)}

    def below(b: int) -> bool:  # b is a jointed body or hangs from one
        while b > 0:
            if b in jointed:
                return True
            b = int(parent[b])
        return False

    robot = {b for b in subtree if below(b)}
    robot |= {int(parent[b]) for b in robot if int(parent[b]) > 0 and int(parent[b]) not in robot}
    return robot


def _owner_bodies(world: World, objtype: int, objid: int) -> list[int]:
    """The bodies an element refers to (mjtObj type and id)."""
    m = world.model
    if objid < 0:
        return []
    if objtype in (1, 2):  # body, xbody
        return [objid]
    if objtype == 3:  # joint
        return [int(m.jnt_bodyid[objid])]
    if objtype == 5:  # geom
        return [int(m.geom_bodyid[objid])]
    if objtype == 6:  # site
        return [int(m.site_bodyid[objid])]
    if objtype == 18:  # tendon
        a, n = int(m.tendon_adr[objid]), int(m.tendon_num[objid])
        out = []
        for w in range(a, a + n):
            kind, oid = int(m.wrap_type[w]), int(m.wrap_objid[w])
            out += _owner_bodies(world, {1: 3, 3: 6, 4: 5, 5: 5}.get(kind, -1), oid)
        return out
    if objtype == 9:  # flex
        a, n = int(m.flex_vertadr[objid]), int(m.flex_vertnum[objid])
        return [int(b) for b in m.flex_vertbodyid[a:a + n]]
    return []


def elements(world: World, robot: set[int], objects: set[int]) -> list[tuple[str, str]]:
    """Tendons, equalities and actuators that touch anything but the world's robot (the
    robot's leave with it), contact pairs and excludes that touch an object:
    ``(element, why)``."""
    m = world.model

    def outside(bodies: list[int]) -> bool:
        return any(b not in robot for b in bodies)

    def touches(bodies: list[int]) -> bool:
        return any(b in objects for b in bodies)

    out = []
    for t in range(m.ntendon):
        if outside(_owner_bodies(world, 18, t)):
            out.append((f"tendon {m.tendon(t).name or t!r}", "OCL's objects are free rigid "
                        "bodies, not tied by tendons"))
    for e in range(m.neq):
        kinds = {0: "connect", 1: "weld", 2: "joint", 3: "tendon", 4: "flex"}
        objtype = int(m.eq_objtype[e]) if hasattr(m, "eq_objtype") else 1
        bodies = (_owner_bodies(world, objtype, int(m.eq_obj1id[e]))
                  + _owner_bodies(world, objtype, int(m.eq_obj2id[e])))
        if outside([b for b in bodies if b > 0]):
            out.append((f"equality {kinds.get(int(m.eq_type[e]), 'constraint')} "
                        f"{m.equality(e).name or e!r}", "OCL has no constraints between "
                        "bodies"))
    for a in range(m.nu):
        kind = {0: 3, 1: 3, 2: 6, 3: 18, 4: 6, 5: 1}.get(int(m.actuator_trntype[a]), -1)
        if outside(_owner_bodies(world, kind, int(m.actuator_trnid[a][0]))):
            out.append((f"actuator {m.actuator(a).name or a!r}", "only OCL's robot is "
                        "actuated"))
    for p in range(m.npair):
        bodies = [int(m.geom_bodyid[m.pair_geom1[p]]), int(m.geom_bodyid[m.pair_geom2[p]])]
        if touches(bodies):
            out.append((f"contact pair {m.pair(p).name or p!r}", "OCL keeps MuJoCo's own "
                        "contact rules"))
    for x in range(m.nexclude):
        sig = int(m.exclude_signature[x])
        if touches([sig >> 16, sig & 0xFFFF]):
            out.append((f"contact exclude {m.exclude(x).name or x!r}", "OCL keeps MuJoCo's own "
                        "contact rules"))
    return out


def free_joint_notes(world: World, roots: list[int]) -> list[str]:
    m = world.model
    damped = []
    for t in roots:
        j = int(m.body_jntadr[t])
        if j < 0:
            continue
        dofs = range(int(m.jnt_dofadr[j]), int(m.jnt_dofadr[j]) + 6)
        if any(m.dof_damping[d] or m.dof_armature[d] or m.dof_frictionloss[d] for d in dofs) \
                or np.any(m.jnt_stiffness[j]):
            damped.append(world.body_name(t))
    if not damped:
        return []
    shown = ", ".join(map(repr, damped[:4])) + (" ..." if len(damped) > 4 else "")
    k = len(damped)
    return [f"{count(k, 'free joint')} {'have' if k > 1 else 'has'} damping, armature, "
            f"friction loss or stiffness ({shown}): OCL's objects move freely; not kept"]


def inertia_notes(world: World, entries: list[tuple[int, list[int], dict[str, Any]]]
                   ) -> list[str]:
    """Objects whose MuJoCo inertia or centre of mass is not their uniform solid's (OCL
    gives boxes and cylinders the solid's, in both engines)."""
    from ocl.scene.model import Box, Cylinder

    m = world.model
    odd = []
    for _, bodies, e in entries:
        if e["shape"] not in ("box", "cylinder") or len(bodies) != 1:
            continue
        b = bodies[0]
        shape = (Box(tuple(e["half_extents"])) if e["shape"] == "box"
                 else Cylinder(e["radius"], e["half_height"]))
        solid = sorted(shape.solid_inertia(e["mass"]))
        have = sorted(float(i) for i in m.body_inertia[b])
        centre = np.array([e["pose"][0], e["pose"][1]])
        off = float(np.linalg.norm(world.body_com(b)[:2] - centre))
        if any(abs(a - s) > 0.05 * max(s, 1e-12) for a, s in zip(have, solid, strict=True)) \
                or off > 1e-3:
            odd.append(e["name"])
    if not odd:
        return []
    shown = ", ".join(map(repr, odd[:4])) + (" ..." if len(odd) > 4 else "")
    k = len(odd)
    return [f"{count(k, 'object')} with an inertia or centre of mass other than the "
            f"uniform solid's ({shown}): OCL gives both engines the solid's"]
