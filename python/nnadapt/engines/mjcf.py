"""MJCF → the links of ``[plant] model = "chain"``: MuJoCo (the ``mujoco``
package) compiles the file, and its body tree, joints and inertias are read
back in URDF's terms (a link frame per body, one joint per body, the joint
axis through the link frame's origin)."""

from __future__ import annotations

import math
import os

import numpy as np

from nnadapt.exceptions import ScenarioError


def unnamed(body: bool, i: int) -> str:
    """The name given to an unnamed MJCF body or joint: its MuJoCo id (see :func:`mujoco_id`)."""
    return f"mjcf_{'body' if body else 'joint'}_{i}"


def mujoco_id(m, body: bool, name: str) -> int:
    """The MuJoCo id of a body or joint by name, including the names of :func:`unnamed`; −1 if none."""
    import mujoco

    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY if body else mujoco.mjtObj.mjOBJ_JOINT, name)
    prefix = f"mjcf_{'body' if body else 'joint'}_"
    if i < 0 and name.startswith(prefix) and name[len(prefix):].isdigit():
        i = int(name[len(prefix):])
    return i


def _quat_mul(a, b) -> np.ndarray:
    """The Hamilton product a ⊗ b of quaternions [w, x, y, z] (the rotation b, then a)."""
    aw, ax, ay, az = (float(v) for v in a)
    bw, bx, by, bz = (float(v) for v in b)
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def _quat_mat(q) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


#: The deepest element nesting read (MJCF bodies nest one level per link; 256 is far past any arm).
#: MuJoCo's XML reader recurses once per level: 20,000 levels would overflow its stack.
MAX_XML_DEPTH = 256
#: Attributes naming a file MuJoCo reads: ``<include file>``, and the assets'.
_FILE_ATTRS = ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback")


def _scan(text: str, shown: str) -> tuple[list[str], list[tuple[str, str]], dict[str, str]]:
    """One streaming pass (expat: no recursion) over an MJCF text: refuses nesting past
    :data:`MAX_XML_DEPTH` and entity declarations (nothing is expanded); returns the ``<include>`` files,
    the asset files ``(tag, file)`` and the ``<compiler>`` folders (``meshdir``, ``texturedir``, ``assetdir``)."""
    from xml.parsers import expat

    includes: list[str] = []
    assets: list[tuple[str, str]] = []
    dirs: dict[str, str] = {}
    depth = 0

    def bad(msg: str) -> ScenarioError:
        return ScenarioError(f"plant.file: {shown}: {msg}", "plant.file", msg)

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal depth
        depth += 1
        if depth > MAX_XML_DEPTH:
            raise bad(f"elements nested more than {MAX_XML_DEPTH} deep (line {parser.CurrentLineNumber})")
        if tag == "compiler":
            dirs.update({k: v for k, v in attrs.items() if k in ("meshdir", "texturedir", "assetdir")})
        for k in _FILE_ATTRS:
            if k in attrs:
                if tag == "include":
                    includes.append(attrs[k])
                else:
                    assets.append((tag, attrs[k]))

    def end(tag: str) -> None:
        nonlocal depth
        depth -= 1

    def entity(*_args) -> None:
        raise bad("declares an XML entity; MJCF files do not need them (nothing is expanded)")

    parser = expat.ParserCreate()
    parser.StartElementHandler, parser.EndElementHandler = start, end
    parser.EntityDeclHandler = entity
    try:
        parser.Parse(text, True)
    except expat.ExpatError as e:
        raise bad(f"not a valid MJCF model: not well-formed XML, {expat.errors.messages[e.code]} (line {e.lineno})") from None
    return includes, assets, dirs


def check_files(path: str, text: str, *, allow_outside: bool = False) -> None:
    """Every file an MJCF model reads, checked before MuJoCo opens any: its includes (at any depth)
    and assets are regular files (:func:`~nnadapt.inputs.read_input`), nested at most
    :data:`MAX_XML_DEPTH` deep, inside the model's folder unless ``allow_outside``."""
    from nnadapt.inputs import read_text

    folder = os.path.dirname(os.path.realpath(path))

    def inside(f: str, what: str, shown: str) -> str:
        full = os.path.realpath(os.path.join(folder, f))
        if not allow_outside and os.path.commonpath([full, folder]) != folder:
            msg = f"{what} {f!r} is outside the model's folder {folder} (allow_outside = true reads it)"
            raise ScenarioError(f"plant.file: {shown}: {msg}", "plant.file", msg)
        return full

    from nnadapt.inputs import check_input

    todo, seen = [(path, text)], {os.path.realpath(path)}
    while todo:
        shown, body = todo.pop()
        includes, assets, dirs = _scan(body, shown)
        for f in includes:
            full = inside(f, "include", shown)
            if full not in seen:
                seen.add(full)
                todo.append((f, read_text(full, ScenarioError, shown=f"plant.file: {path}: include {f!r}")))
        for tag, f in assets:
            # MuJoCo's folders: textures in texturedir, the other assets in meshdir; assetdir for both.
            sub = dirs.get("texturedir" if tag == "texture" else "meshdir") or dirs.get("assetdir") or ""
            full = inside(os.path.join(sub, f), "asset", shown)
            if os.path.lexists(full):  # a missing asset is MuJoCo's to name; a FIFO, a device or a loop is ours
                check_input(full, ScenarioError, shown=f"plant.file: {path}: asset {f!r}")


def load_model(path: str, *, allow_outside: bool = False):
    """The compiled MuJoCo model of an MJCF file (ScenarioError naming the file otherwise). The file
    and everything it includes are read through :mod:`nnadapt.inputs` and checked (:func:`check_files`)."""
    try:
        import mujoco
    except ImportError:
        raise ScenarioError(f"{path}: reading MJCF needs the mujoco package (pip install 'nnadapt[engines]')",
                            "plant.file", "mujoco is not installed") from None
    from nnadapt._core import bundled_model
    from nnadapt.inputs import check_path, read_text

    text = bundled_model(path, "mjcf")
    if text is None:
        path = check_path(path, ScenarioError, key="plant.file")
        check_files(path, read_text(path, ScenarioError, shown=f"plant.file: {path}"), allow_outside=allow_outside)
    try:
        if text is not None:
            return mujoco.MjModel.from_xml_string(text)
        return mujoco.MjModel.from_xml_path(path)
    except ValueError as e:  # MuJoCo's compiler errors name the element and line
        msg = " ".join(str(e).split())
        raise ScenarioError(f"plant.file: {path}: not a valid MJCF model: {msg}", "plant.file", msg) from None


def _limits(m, j: int) -> dict:
    """URDF's ``<limit>`` of joint ``j`` in MuJoCo's terms: ``range`` (when limited) → lower/upper, and
    effort from the joint's ``actuatorfrcrange`` (when actuatorfrclimited) and from each actuator on
    the joint (``forcerange`` × gear; a motor's ``ctrlrange`` × gain × gear), the smallest of them;
    an asymmetric range gives its smaller side (our limit is |u| ≤ effort)."""
    import mujoco

    out: dict = {}
    if m.jnt_limited[j]:
        out["lower"], out["upper"] = (float(x) for x in m.jnt_range[j])
    efforts = []
    if m.jnt_actfrclimited[j]:
        efforts.append(float(np.min(np.abs(m.jnt_actfrcrange[j]))))
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT) or int(m.actuator_trnid[a, 0]) != j:
            continue
        gear = abs(float(m.actuator_gear[a, 0]))
        if m.actuator_forcelimited[a]:
            efforts.append(gear * float(np.min(np.abs(m.actuator_forcerange[a]))))
        motor = (int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
                 and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
                 and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE))
        if motor and m.actuator_ctrllimited[a]:
            efforts.append(gear * abs(float(m.actuator_gainprm[a, 0])) * float(np.min(np.abs(m.actuator_ctrlrange[a]))))
    efforts = [e for e in efforts if e > 0.0]  # a one-sided range (a side of 0) has no symmetric limit
    if efforts:
        out["effort"] = min(efforts)
    return out


def arm_bodies(m, joints: list[str], path: str = "the model") -> set[int]:
    """The bodies kept when `joints` name the arm: every body but those of a separate mechanism, i.e. a
    subtree hung from the world that has moving joints and none of `joints` (an object on slide or free
    joints in a scene). The arm's own branches, locked joints and fixed bodies (a table) stay."""
    import mujoco

    jnames = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or unnamed(False, j): j for j in range(m.njnt)}
    missing = [j for j in joints if j not in jnames]
    if missing:
        msg = f"no joint is named {', '.join(repr(j) for j in missing)} in {path} (joints: {', '.join(jnames)})"
        raise ScenarioError(f"plant.joints: {msg}", "plant.joints", msg)
    named = {int(m.jnt_bodyid[jnames[j]]) for j in joints}

    def top(b: int) -> int:  # the body below the world that b hangs from
        while int(m.body_parentid[b]) != 0:
            b = int(m.body_parentid[b])
        return b

    tops = {b: top(b) for b in range(1, m.nbody)}
    arm_tops = {tops[b] for b in named}
    moving_tops = {tops[b] for b in range(1, m.nbody) if int(m.body_jntnum[b]) > 0}
    return {b for b, t in tops.items() if t in arm_tops or t not in moving_tops}


def chain_table(path: str, *, allow_outside: bool = False, joints: list[str] | None = None) -> dict:
    """``{"model": "chain", "links": [...], "gravity": [...], "source": "mjcf:<path>"}`` of an MJCF file.
    Gravity is the file's ``<option gravity>``; unnamed bodies and joints are named by their ids; each
    link frame's rotation is MuJoCo's quaternion (``quat``), each joint's limits from :func:`_limits`.
    With ``joints`` (``plant.joints``), a scene's separate mechanisms are left out (:func:`arm_bodies`)."""
    import mujoco

    m = load_model(path, allow_outside=allow_outside)
    bad = lambda msg: ScenarioError(f"plant.file: {path}: {msg}", "plant.file", msg)  # noqa: E731
    name = lambda kind, i: mujoco.mj_id2name(m, kind, i) or unnamed(kind == mujoco.mjtObj.mjOBJ_BODY, i)  # noqa: E731
    arm = arm_bodies(m, joints, path) if joints else None
    links = [{"name": "world", "mass": 0.0}]
    shift = {0: np.zeros(3)}  # per body: its joint's anchor in the body frame (our link frame's origin)
    for b in range(1, m.nbody):
        if arm is not None and b not in arm:
            continue
        bname = name(mujoco.mjtObj.mjOBJ_BODY, b)
        nj = int(m.body_jntnum[b])
        if nj > 1:
            raise bad(f"body '{bname}' has {nj} joints; a serial arm has at most one per body (split it into "
                      "bodies; or, if it is not part of the arm, name the arm's joints in plant.joints)")
        parent = int(m.body_parentid[b])
        rot = _quat_mat(m.body_quat[b])
        link = {"name": bname, "parent": name(mujoco.mjtObj.mjOBJ_BODY, parent), "type": "fixed"}
        anchor = np.zeros(3)
        if nj == 1:
            j = int(m.body_jntadr[b])
            jt = int(m.jnt_type[j])
            if jt == mujoco.mjtJoint.mjJNT_HINGE:
                link["type"] = "revolute"
            elif jt == mujoco.mjtJoint.mjJNT_SLIDE:
                link["type"] = "prismatic"
            else:
                kind = {mujoco.mjtJoint.mjJNT_FREE: "free", mujoco.mjtJoint.mjJNT_BALL: "ball"}.get(jt, str(jt))
                raise bad(f"joint '{name(mujoco.mjtObj.mjOBJ_JOINT, j)}' is a {kind} joint; a serial arm has hinge and slide joints")
            link["joint"] = name(mujoco.mjtObj.mjOBJ_JOINT, j)
            axis = np.array(m.jnt_axis[j], dtype=float)
            link["axis"] = [float(x) for x in axis]
            anchor = np.array(m.jnt_pos[j], dtype=float)
            ref = float(m.qpos0[m.jnt_qposadr[j]])
        # Our link frame is MuJoCo's body frame moved to the joint's anchor.
        origin = np.array(m.body_pos[b], dtype=float) - shift[parent] + rot @ anchor
        # The rotation as MuJoCo's quaternion, not roll-pitch-yaw: read back from a rotation near ±90°
        # pitch, rpy is ill-conditioned (asin near 1 loses half the digits: 2e-8 rad on UR5e).
        quat = np.array(m.body_quat[b], dtype=float)
        if nj == 1 and ref != 0.0:
            # MuJoCo's frames are those at qpos = ref (the joint's `ref`); ours at q = 0, with q = qpos.
            u = axis / np.linalg.norm(axis)
            if link["type"] == "revolute":
                quat = _quat_mul(quat, np.r_[math.cos(-ref / 2), math.sin(-ref / 2) * u])
            else:
                origin = origin - ref * (rot @ u)
        link["xyz"] = [float(x) for x in origin]
        link["quat"] = [float(x) for x in quat]
        if nj == 1 and (limits := _limits(m, j)):
            link["limits"] = limits
        ri = _quat_mat(m.body_iquat[b])
        ic = ri @ np.diag(m.body_inertia[b]) @ ri.T
        link["mass"] = float(m.body_mass[b])
        link["com"] = [float(x) for x in np.array(m.body_ipos[b]) - anchor]
        link["inertia"] = [float(ic[0, 0]), float(ic[0, 1]), float(ic[0, 2]), float(ic[1, 1]), float(ic[1, 2]), float(ic[2, 2])]
        shift[b] = anchor
        links.append(link)
    return {"model": "chain", "links": links, "gravity": [float(x) for x in m.opt.gravity], "source": f"mjcf:{path}"}
