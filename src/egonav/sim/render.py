"""MuJoCo renderer: RGB, metric planar depth and semantic labels from the robot's camera.

The low-level ``mjr`` path renders RGB + depth in one pass and the segmentation in a second pass.
Visible boxes (the scene's boxes and its decor) are merged into one mesh per (material, class) with
explicit UVs laid as each material's kind says (see ``egonav.sim.textures``); invisible primitive boxes
of the scene's boxes alone are the colliders. Light: a directional daylight plus the ceiling lamps
nearest the camera (OpenGL's fixed pipeline lights eight at a time). Real-time shadows cost 70 ms a frame
with Mesa's software rasteriser, so there are none; walls carry a baked darkening toward floor and ceiling
instead. Anti-aliasing is off so that depth is exact.
``MUJOCO_GL`` defaults to ``egl``; ``osmesa`` is the fallback.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from egonav.sim.robot import RobotConfig
from egonav.sim.scene import Scene, Semantic
from egonav.sim.textures import KINDS, render_texture, texture_size

__all__ = ["GLUnavailableError", "Lighting", "MujocoRenderer", "RenderedView"]

NEAR_M, FAR_M = 0.05, 50.0
PERSON_RADIUS_M = 0.25
_PERSON_HEIGHT_M = 1.7
_ROBOT_GROUP, _COLLIDER_GROUP = 3, 4
_ACTIVE_LAMPS = 7  # plus the daylight: the eight lights of OpenGL's fixed pipeline


class GLUnavailableError(RuntimeError):
    """No OpenGL backend could create an offscreen context."""


@dataclass(frozen=True)
class Lighting:
    """Scene lighting: daylight (a directional light plus ambient, tinted by ``colour``) and the ceiling
    lamps (spot lights pointing down, tinted by ``lamp_colour``).

    ``azimuth_deg``/``elevation_deg`` give the direction the daylight comes from.
    """

    intensity: float = 0.4
    ambient: float = 0.5
    colour: tuple[float, float, float] = (1.0, 0.98, 0.95)
    azimuth_deg: float = 30.0
    elevation_deg: float = 60.0
    lamp_intensity: float = 0.3
    lamp_colour: tuple[float, float, float] = (1.0, 0.96, 0.88)

    @classmethod
    def shifted(cls) -> Lighting:
        """Evening: dim, warm daylight from another side and warmer, brighter lamps (the lighting change
        between mapping and navigation)."""
        return cls(intensity=0.15, ambient=0.3, colour=(1.0, 0.8, 0.6), azimuth_deg=200.0, elevation_deg=20.0,
                   lamp_intensity=0.5, lamp_colour=(1.0, 0.85, 0.65))


@dataclass(frozen=True, eq=False)
class RenderedView:
    """rgb: H×W×3 uint8; depth: H×W float32 planar metres (NaN: nothing within range); labels: H×W uint8
    Semantic (None when the render was asked for none)."""

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray | None


def _import_mujoco():
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


_PROBE = "import os, mujoco; c = mujoco.GLContext(8, 8); c.make_current(); c.free()"
_GL_BACKENDS = ("egl", "osmesa", "glfw")
_GL_PACKAGES = {"egl": "libegl1 and libgl1-mesa-dri", "osmesa": "libosmesa6", "glfw": "a display (X server)"}


def _gl_advice(failed: str, err: Exception) -> str:
    """Say which backends were tried (each other one in a subprocess) and how to enable one."""
    import subprocess
    import sys

    lines = [f"MuJoCo could not create an offscreen OpenGL context with MUJOCO_GL={failed!r}: {err}."]
    working = []
    for backend in (b for b in _GL_BACKENDS if b != failed):
        probe = subprocess.run([sys.executable, "-c", _PROBE], env={**os.environ, "MUJOCO_GL": backend},
                               capture_output=True, text=True, timeout=60)
        ok = probe.returncode == 0
        lines.append(f"  tried MUJOCO_GL={backend}: {'works' if ok else 'fails'}")
        if ok:
            working.append(backend)
    if working:
        lines.append(f"Set MUJOCO_GL={working[0]} before starting egonav.")
    else:
        lines.append("No backend works. Install one: " + "; ".join(f"{b} needs {p}" for b, p in _GL_PACKAGES.items())
                     + " (Debian: apt-get install libegl1 libgl1-mesa-dri, or libosmesa6).")
    return "\n".join(lines)


_FACES = [  # (normal axis, sign, the two in-face axes)
    (0, 1, (1, 2)), (0, -1, (1, 2)), (1, 1, (0, 2)), (1, -1, (0, 2)), (2, 1, (0, 1)), (2, -1, (0, 1)),
]


def _box_mesh(centre, half, yaw, anchor: str = "world",
              tile_m: tuple[float, float] | None = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """24 vertices, normals, UVs and 12 triangles of a box, in world coordinates.

    UVs: ``world``: metres from the world origin along the face's axes over ``tile_m`` (floors and walls
    line up across boxes); ``box``: from the box's lower corner over ``tile_m``; ``fit``: 0–1 over each
    face, with u running left to right seen from outside the face.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    verts, normals, uvs, faces = [], [], [], []
    for axis, sign, (a, b) in _FACES:
        corners = []
        for ua, ub in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = np.zeros(3)
            p[axis], p[a], p[b] = sign * half[axis], ua * half[a], ub * half[b]
            corners.append(p)
        n = np.zeros(3)
        n[axis] = sign
        base = len(verts)
        # seen from outside, the face's first in-face axis runs right for +x, −y and ±z faces, left otherwise
        mirrored = (axis == 0 and sign < 0) or (axis == 1 and sign > 0)
        for p in corners:
            world = rot @ p + np.asarray(centre)
            verts.append(world)
            normals.append(rot @ n)
            if anchor == "fit":
                u = (p[a] + half[a]) / (2 * half[a])
                uvs.append((1.0 - u if mirrored else u, (p[b] + half[b]) / (2 * half[b])))
            else:
                offset = (centre[a], centre[b]) if anchor == "world" else (half[a], half[b])
                uvs.append(((p[a] + offset[0]) / tile_m[0], (p[b] + offset[1]) / tile_m[1]))
        tri = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
        # in-face axes (a, b) are ordered so that a × b = +axis for axes 0 and 2, −axis for axis 1
        if axis == 1:
            tri = [(i, k, j) for i, j, k in tri]
        faces += [(base + i, base + j, base + k) for i, j, k in tri]
    return np.array(verts), np.array(normals), np.array(uvs), np.array(faces)


class MujocoRenderer:
    """Renders a :class:`Scene` from the robot's camera; optionally with moving people (cylinders).

    Not thread-safe; render from the thread that created it.
    """

    def __init__(self, scene: Scene, robot: RobotConfig, *, lighting: Lighting | None = None, num_people: int = 0) -> None:
        mujoco = _import_mujoco()
        self._mj = mujoco
        self.robot = robot
        self.num_people = num_people
        spec = mujoco.MjSpec()
        spec.modelname = f"{scene.family}_{scene.seed}"
        self._add_materials(spec, scene)
        self._add_boxes(spec, scene)
        self._add_robot(spec, robot)
        self._add_people(spec, num_people)
        light = spec.worldbody.add_light(name="sun", pos=[0, 0, 10])
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.castshadow = False
        self._lamps = np.asarray(scene.lamps, dtype=float).reshape(-1, 3)
        for k, pos in enumerate(self._lamps):
            lamp = spec.worldbody.add_light(name=f"lamp{k}", pos=pos.tolist(), dir=[0.0, 0.0, -1.0])
            lamp.type = mujoco.mjtLightType.mjLIGHT_SPOT
            lamp.castshadow = False
            lamp.cutoff = 85.0
            lamp.exponent = 2.0
            lamp.attenuation = [0.3, 0.15, 0.08]
        self.model = spec.compile()
        m = self.model
        m.vis.quality.offsamples = 0
        m.vis.global_.offwidth = max(robot.width_px, 64)
        m.vis.global_.offheight = max(robot.height_px, 64)
        m.vis.map.znear = NEAR_M / m.stat.extent
        m.vis.map.zfar = FAR_M / m.stat.extent
        m.vis.headlight.active = 0
        self.data = mujoco.MjData(m)
        self._geom_semantic = self._semantic_table(scene)
        self._context, self._mjr = self._make_context(robot.width_px, robot.height_px)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 10)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[_ROBOT_GROUP] = 0
        self._option.geomgroup[_COLLIDER_GROUP] = 0
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "eye")
        self._viewport = mujoco.MjrRect(0, 0, robot.width_px, robot.height_px)
        self._rgb = np.empty((robot.height_px, robot.width_px, 3), dtype=np.uint8)
        self._depth = np.empty((robot.height_px, robot.width_px), dtype=np.float32)
        self._seg = np.empty((robot.height_px, robot.width_px, 3), dtype=np.uint8)
        self.set_lighting(lighting or Lighting())

    # ----------------------------------------------------------------------------------------- build
    def _make_context(self, width: int, height: int):
        backend = os.environ.get("MUJOCO_GL", "egl")
        try:
            if self._mj.GLContext is None:
                raise RuntimeError("mujoco loaded no OpenGL backend")
            context = self._mj.GLContext(width, height)
            context.make_current()
            return context, self._mj.MjrContext(self.model, self._mj.mjtFontScale.mjFONTSCALE_50)
        except Exception as err:  # noqa: BLE001 - any backend failure is reported with advice
            raise GLUnavailableError(_gl_advice(backend, err)) from err

    def _add_materials(self, spec, scene: Scene) -> None:
        mj = self._mj
        for name, recipe in sorted(scene.materials.items()):
            height, width = texture_size(recipe)
            tex = spec.add_texture(name=f"tex_{name}", type=mj.mjtTexture.mjTEXTURE_2D, width=width, height=height,
                                   nchannel=3)
            tex.data = render_texture(recipe).tobytes()
            mat = spec.add_material(name=f"mat_{name}")
            mat.textures[mj.mjtTextureRole.mjTEXROLE_RGB] = f"tex_{name}"
            kind = KINDS[recipe["kind"]]
            mat.specular = kind.specular
            mat.shininess = 0.3
            mat.emission = kind.emission
        person = spec.add_material(name="mat_person")
        person.rgba = [0.75, 0.3, 0.25, 1.0]

    def _add_boxes(self, spec, scene: Scene) -> None:
        mj = self._mj
        groups: dict[tuple[str, int], list] = {}
        for box in scene.boxes + scene.decor:
            groups.setdefault((box.material, int(box.semantic)), []).append(box)
        self._group_semantics = []
        for k, ((material, semantic), boxes) in enumerate(sorted(groups.items())):
            kind = KINDS[scene.materials[material]["kind"]]
            parts = [_box_mesh(b.centre, b.half, b.yaw, kind.anchor, kind.tile_m) for b in boxes]
            offset = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
            verts = np.concatenate([p[0] for p in parts])
            mesh = spec.add_mesh(name=f"mesh{k}")
            mesh.uservert = verts.ravel().tolist()
            mesh.usernormal = np.concatenate([p[1] for p in parts]).ravel().tolist()
            mesh.usertexcoord = np.concatenate([p[2] for p in parts]).ravel().tolist()
            mesh.userface = np.concatenate([p[3] + o for p, o in zip(parts, offset)]).ravel().tolist()
            spec.worldbody.add_geom(name=f"vis{k}", type=mj.mjtGeom.mjGEOM_MESH, meshname=f"mesh{k}",
                                    material=f"mat_{material}", contype=0, conaffinity=0, group=0)
            self._group_semantics.append(semantic)
        for i, box in enumerate(scene.boxes):
            if box.semantic in (Semantic.FLOOR, Semantic.CEILING):
                continue
            spec.worldbody.add_geom(name=f"col{i}", type=mj.mjtGeom.mjGEOM_BOX, size=list(box.half),
                                    pos=list(box.centre), quat=[math.cos(box.yaw / 2), 0, 0, math.sin(box.yaw / 2)],
                                    rgba=[0, 0, 0, 0], group=_COLLIDER_GROUP, contype=1, conaffinity=1)

    def _add_robot(self, spec, robot: RobotConfig) -> None:
        mj = self._mj
        body = spec.worldbody.add_body(name="robot")
        body.add_joint(name="x", type=mj.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        body.add_joint(name="y", type=mj.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
        body.add_joint(name="yaw", type=mj.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
        body.add_geom(name="robot_body", type=mj.mjtGeom.mjGEOM_CYLINDER, size=[robot.radius_m, (robot.height_m - 0.05) / 2, 0],
                      pos=[0, 0, 0.05 + (robot.height_m - 0.05) / 2], group=_ROBOT_GROUP, contype=1, conaffinity=1, mass=1.0)
        p = math.radians(robot.camera_pitch_down_deg)
        cam = body.add_camera(name="eye", pos=[0, 0, robot.camera_height_m], fovy=math.degrees(robot.camera().vfov_rad))
        # camera x = base −y (image right), camera y = image up: looking along base +x, pitched down by p
        cam.alt.type = mj.mjtOrientation.mjORIENTATION_XYAXES
        cam.alt.xyaxes = [0, -1, 0, math.sin(p), 0, math.cos(p)]

    def _add_people(self, spec, count: int) -> None:
        mj = self._mj
        for i in range(count):
            body = spec.worldbody.add_body(name=f"person{i}", mocap=True, pos=[0, 0, -10])
            body.add_geom(name=f"person_geom{i}", type=mj.mjtGeom.mjGEOM_CYLINDER,
                          size=[PERSON_RADIUS_M, _PERSON_HEIGHT_M / 2, 0], pos=[0, 0, _PERSON_HEIGHT_M / 2],
                          material="mat_person", contype=0, conaffinity=0, group=0)

    def _semantic_table(self, scene: Scene) -> np.ndarray:
        """Model geom id → Semantic label."""
        m, mj = self.model, self._mj
        table = np.zeros(m.ngeom, dtype=np.uint8)
        for k, semantic in enumerate(self._group_semantics):
            table[mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"vis{k}")] = semantic
        for i in range(self.num_people):
            table[mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"person_geom{i}")] = Semantic.PERSON
        return table

    # ------------------------------------------------------------------------------------------- use
    def set_lighting(self, lighting: Lighting) -> None:
        m = self.model
        colour = np.asarray(lighting.colour, dtype=float)
        az, el = math.radians(lighting.azimuth_deg), math.radians(lighting.elevation_deg)
        # direction the light travels: from the sky at (azimuth, elevation) toward the scene
        m.light_dir[0] = [-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), -math.sin(el)]
        m.light_diffuse[0] = lighting.intensity * colour
        m.light_ambient[0] = lighting.ambient * colour
        m.light_specular[0] = 0.1 * colour
        lamp_colour = lighting.lamp_intensity * np.asarray(lighting.lamp_colour, dtype=float)
        for k in range(1, m.nlight):
            m.light_diffuse[k] = lamp_colour
            m.light_ambient[k] = 0.0
            m.light_specular[k] = 0.2 * lamp_colour
        self.lighting = lighting

    def _light_nearest_lamps(self, xy: np.ndarray) -> None:
        """Switch on the lamps nearest the camera (the fixed pipeline lights at most eight)."""
        if len(self._lamps) <= _ACTIVE_LAMPS:
            return
        near = np.argsort(np.hypot(*(self._lamps[:, :2] - xy).T), kind="stable")[:_ACTIVE_LAMPS]
        active = np.zeros(len(self._lamps), dtype=np.uint8)
        active[near] = 1
        self.model.light_active[1:] = active

    def set_people(self, positions_xy: np.ndarray) -> None:
        """Place the people (num_people, 2) in metres; a NaN row hides that person."""
        pos = np.asarray(positions_xy, dtype=float).reshape(self.num_people, 2)
        for i, (x, y) in enumerate(pos):
            self.data.mocap_pos[i] = [x, y, 0.0] if np.isfinite([x, y]).all() else [0.0, 0.0, -10.0]

    def _set_pose(self, pose: np.ndarray) -> None:
        self.data.qpos[:3] = pose
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_camlight(self.model, self.data)

    def render(self, pose: np.ndarray, labels: bool = True) -> RenderedView:
        """RGB, depth and (with ``labels``; a second render pass) labels from the camera of a robot at world
        pose (x, y, yaw)."""
        mj, m = self._mj, self.model
        self._context.make_current()
        self._set_pose(np.asarray(pose, dtype=float))
        self._light_nearest_lamps(np.asarray(pose, dtype=float)[:2])
        mj.mjv_updateScene(m, self.data, self._option, None, self._camera, mj.mjtCatBit.mjCAT_ALL, self._scene)
        mj.mjr_render(self._viewport, self._scene, self._mjr)
        mj.mjr_readPixels(self._rgb, self._depth, self._viewport, self._mjr)
        view = RenderedView(np.flipud(self._rgb).copy(), self._metric_depth(), None)
        if not labels:
            return view
        self._scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            mj.mjr_render(self._viewport, self._scene, self._mjr)
            mj.mjr_readPixels(self._seg, None, self._viewport, self._mjr)
        finally:
            self._scene.flags[mj.mjtRndFlag.mjRND_SEGMENT] = 0
            self._scene.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 0
        return RenderedView(view.rgb, view.depth, self._labels())

    def _metric_depth(self) -> np.ndarray:
        # Reversed-Z buffer (mjDEPTH_ZEROFAR): buf = n (f − z) / (z (f − n)), so z = n f / (buf (f − n) + n).
        m = self.model
        near, far = m.vis.map.znear * m.stat.extent, m.vis.map.zfar * m.stat.extent
        buf = np.flipud(self._depth).astype(np.float64)
        depth = near * far / (buf * (far - near) + near)
        depth[(buf <= 0.0) | (depth > self.robot.max_depth_m)] = np.nan
        return depth.astype(np.float32)

    def _labels(self) -> np.ndarray:
        seg = np.flipud(self._seg).astype(np.int64)
        index = seg[..., 0] + (seg[..., 1] << 8) + (seg[..., 2] << 16) - 1
        scene_geoms = self._scene.geoms
        objid = np.array([scene_geoms[k].objid for k in range(self._scene.ngeom)] + [-1], dtype=np.int64)
        valid = (index >= 0) & (index < self._scene.ngeom)
        geom = np.where(valid, objid[np.where(valid, index, -1)], -1)
        return np.where(geom >= 0, self._geom_semantic[np.maximum(geom, 0)], Semantic.NONE).astype(np.uint8)

    def close(self) -> None:
        """Free the GL resources in this renderer's own context (safe to call twice)."""
        if getattr(self, "_mjr", None) is not None:
            self._context.make_current()
            self._mjr.free()
            self._mjr = None
        if getattr(self, "_context", None) is not None:
            self._context.free()
            self._context = None

    def __del__(self) -> None:
        # Freeing GL objects while another renderer's context is current would destroy that
        # renderer's buffers, so release ours explicitly in our own context.
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn down the GL library
            pass

    def contact_count(self, pose: np.ndarray) -> int:
        """Number of MuJoCo contacts between the robot's cylinder and the scene's colliders at a pose."""
        self.data.qpos[:3] = np.asarray(pose, dtype=float)
        self._mj.mj_fwdPosition(self.model, self.data)
        return int(self.data.ncon)
