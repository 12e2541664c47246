"""A procedural house in pybullet: TinyRenderer (or EGL on a GPU) draws RGB, depth and segmentation.

One :class:`BulletRenderer` owns one ``pybullet.connect(pybullet.DIRECT)`` client and passes its id to every
call, so several in one process do not interfere; the scaling model is one per worker process (each render
is single-threaded).

Scene construction follows the renderer's cost model: TinyRenderer pays for pixel area and for triangles
that reach far outside the view, not for the body count (at 160x120 on one core, an empty scene ~3,600
frames/s, one 6 m x 6 m floor box ~1,140, one 20 m x 20 m floor box ~540; textures cost ~15 %, shadows 3x;
docs/simulator.md). So each room is three textured meshes (floor, ceiling, its own walls, with UVs in
metres so textures tile instead of stretching), each object one multi-link body of primitives, shadows off.
"""

from __future__ import annotations

import hashlib
import math
import time
from pathlib import Path

import numpy as np

from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.camera import AgentPose, depth_from_buffer, projection_matrix, view_matrix
from pixnav_cli.sim.house import House
from pixnav_cli.sim.meshes import Mesh, cached_file
from pixnav_cli.sim.observation import Observation
from pixnav_cli.sim.portals import visible_rooms
from pixnav_cli.sim.semantics import semantic_lut
from pixnav_cli.sim.textures import period_m, texture_file


def _quat_z(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]


class BulletRenderer:
    """``BulletRenderer(house, cfg).render(pose, semantic)`` -> :class:`Observation`; ``close()`` when done."""

    name = "tiny"

    def __init__(self, house: House, cfg):
        import pybullet as p

        self.p = p
        self.house = house
        self.cfg = cfg
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise SimulatorError("pybullet could not open a DIRECT client: check the pybullet install")
        self._renderer = p.ER_TINY_RENDERER
        self._closed = False
        try:
            if cfg.render.backend == "egl":
                self._load_egl()
                self.name = "egl"
            t0 = time.perf_counter()
            self._instance_of_body: dict[int, int] = {}
            self._room_bodies: dict[int, list[tuple[int, int, list[float]]]] = {r.id: [] for r in house.rooms}
            self._textures: dict[str, int] = {}
            self._build()
            self.build_time_s = time.perf_counter() - t0
        except BaseException:
            self.close()
            raise
        self._set_luts()
        self._set_camera_matrices()
        self._doors_of = {r.id: [d for d in house.doors if r.id in (d.room_a, d.room_b)] for r in house.rooms}
        self._shown = set(self._room_bodies)

    # -------------------------------------------------------------------------------------- lifecycle
    def _load_egl(self) -> None:
        import importlib.util

        spec = importlib.util.find_spec("eglRenderer")
        plugin = -1
        if spec is not None and spec.origin and egl_works():
            plugin = self.p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=self.client)
        if plugin < 0:
            raise SimulatorError(
                "render.backend=egl but pybullet's eglRenderer plugin could not be loaded (no EGL driver or GPU?): "
                "use --set render.backend=tiny"
            )
        self._renderer = self.p.ER_BULLET_HARDWARE_OPENGL

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self.p.disconnect(physicsClientId=self.client)
            except Exception:  # the client may already be gone
                pass

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()

    # -------------------------------------------------------------------------------------- building
    def _texture(self, material) -> int:
        return self._load_texture(texture_file(material))

    def _load_texture(self, path: Path) -> int:
        """pybullet's texture id of the PNG at `path`, loaded once per client."""
        key = str(path)
        if key not in self._textures:
            self._textures[key] = self.p.loadTexture(key, physicsClientId=self.client)
        return self._textures[key]

    def _mesh_body(self, mesh: Mesh, material) -> int:
        p = self.p
        # an OBJ file rather than vertices= : pybullet's EGL renderer cannot draw vertex-defined meshes
        vs = p.createVisualShape(p.GEOM_MESH, fileName=str(mesh.obj_file()), physicsClientId=self.client)
        body = p.createMultiBody(0, -1, vs, physicsClientId=self.client)
        p.changeVisualShape(body, -1, textureUniqueId=self._texture(material), rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)
        self._instance_of_body[body] = 0
        return body

    def _show_room(self, rid: int, show: bool) -> None:
        """TinyRenderer skips shapes with alpha 0 entirely: hiding a room costs nothing at render time."""
        for body, link, rgba in self._room_bodies[rid]:
            self.p.changeVisualShape(body, link, rgbaColor=rgba if show else [1, 1, 1, 0], physicsClientId=self.client)

    def _update_visibility(self, pose: AgentPose) -> None:
        if not self.cfg.render.portal_culling:
            want = set(self._room_bodies)
        else:
            want = visible_rooms(self.house, pose, self.cfg.camera, self._doors_of)
        for rid in self._shown - want:
            self._show_room(rid, False)
        for rid in want - self._shown:
            self._show_room(rid, True)
        self._shown = want

    def _build(self) -> None:
        h = self.house
        H = h.wall_height_m
        P = np.array
        for r in h.rooms:
            fm, wm = h.floor_materials[r.id], h.wall_materials[r.id]
            floor = Mesh(period_m(fm))
            floor.quad(P([[r.x0, r.y0, 0.0], [r.x1, r.y0, 0.0], [r.x1, r.y1, 0.0], [r.x0, r.y1, 0.0]]), P([0, 0, 1.0]))
            ceil = Mesh(period_m(h.ceiling_material))
            ceil.quad(P([[r.x0, r.y0, H], [r.x1, r.y0, H], [r.x1, r.y1, H], [r.x0, r.y1, H]]), P([0, 0, -1.0]))
            bodies = [self._mesh_body(floor, fm), self._mesh_body(ceil, h.ceiling_material)]
            walls = Mesh(period_m(wm))
            for w in h.walls:
                if w.room_id == r.id:
                    walls.box_sides((w.x0, w.y0, w.z0), (w.x1, w.y1, w.z1), bottom=w.z0 > 0, room=r)
            bodies.append(self._mesh_body(walls, wm))
            self._room_bodies[r.id] += [(b, -1, [1.0, 1.0, 1.0, 1.0]) for b in bodies]
        for o in h.objects:
            body = self._object_body(o, o.parts)
            self._instance_of_body[body] = o.id
            self._room_bodies[o.room_id] += [(body, i - 1, list(q.rgba)) for i, q in enumerate(o.parts)]
        for rid in {d.room_id for d in h.decor}:  # one body per room for all its decoration
            parts = [q for d in h.decor if d.room_id == rid for q in d.parts]
            body = self._object_body(None, parts)
            self._instance_of_body[body] = 0
            self._room_bodies[rid] += [(body, i - 1, list(q.rgba)) for i, q in enumerate(parts)]

    def _visual(self, part) -> int:
        p = self.p
        c = self.client
        if part.shape == "box":
            return p.createVisualShape(p.GEOM_BOX, halfExtents=list(part.size), rgbaColor=list(part.rgba), physicsClientId=c)
        if part.shape == "cylinder":
            return p.createVisualShape(p.GEOM_CYLINDER, radius=part.size[0], length=2 * part.size[2],
                                       rgbaColor=list(part.rgba), physicsClientId=c)
        return p.createVisualShape(p.GEOM_SPHERE, radius=part.size[0], rgbaColor=list(part.rgba), physicsClientId=c)

    def _object_body(self, obj, parts) -> int:
        """One multi-link body: the first part is the base, the others fixed links."""
        p = self.p
        vis = [self._visual(q) for q in parts]
        k = len(vis) - 1
        first = parts[0]
        base_pos = np.array(first.center)
        base_yaw = first.yaw
        inv = np.array([[math.cos(base_yaw), math.sin(base_yaw)], [-math.sin(base_yaw), math.cos(base_yaw)]])
        link_pos = []
        link_orn = []
        for q in parts[1:]:
            d = np.array(q.center) - base_pos
            xy = inv @ d[:2]
            link_pos.append([float(xy[0]), float(xy[1]), float(d[2])])
            link_orn.append(_quat_z(q.yaw - base_yaw))
        body = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=vis[0],
            basePosition=base_pos.tolist(),
            baseOrientation=_quat_z(base_yaw),
            linkMasses=[0] * k,
            linkCollisionShapeIndices=[-1] * k,
            linkVisualShapeIndices=vis[1:],
            linkPositions=link_pos,
            linkOrientations=link_orn,
            linkInertialFramePositions=[[0, 0, 0]] * k,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * k,
            linkParentIndices=[0] * k,
            linkJointTypes=[p.JOINT_FIXED] * k,
            linkJointAxis=[[0, 0, 1]] * k,
            physicsClientId=self.client,
        )
        return body

    def _set_luts(self) -> None:
        n = max(self._instance_of_body) + 2
        inst = np.zeros(n, np.int32)  # index = body uid + 1 (uid -1 is the background)
        for body, iid in self._instance_of_body.items():
            inst[body + 1] = iid
        self._inst_lut = inst
        self._sem_lut = semantic_lut(self.house.objects)

    # ----------------------------------------------------------------------------------------- camera
    def set_camera(self, cfg) -> None:
        """Swap the camera (height, FOV, resolution) without rebuilding the house."""
        self.cfg = cfg
        self._set_camera_matrices()

    def _set_camera_matrices(self) -> None:
        self._proj = projection_matrix(self.cfg.camera)
        lt = self.house.lighting
        self._light = dict(
            lightDirection=list(lt.direction),
            lightColor=list(lt.color),
            lightAmbientCoeff=lt.ambient,
            lightDiffuseCoeff=lt.diffuse,
            lightSpecularCoeff=lt.specular,
            shadow=1 if self.cfg.render.shadows else 0,
        )

    def _floor_z(self, pose: AgentPose) -> float:
        return 0.0

    def render(self, pose: AgentPose, semantic: bool = True) -> Observation:
        """Render `pose`; semantic=False skips the segmentation buffer (faster)."""
        p = self.p
        cam = self.cfg.camera
        flags = 0 if semantic else p.ER_NO_SEGMENTATION_MASK
        self._update_visibility(pose)
        _, _, rgba, depth, seg = p.getCameraImage(
            cam.width,
            cam.height,
            viewMatrix=view_matrix(pose, cam, self._floor_z(pose)),
            projectionMatrix=self._proj,
            renderer=self._renderer,
            flags=flags,
            physicsClientId=self.client,
            **self._light,
        )
        rgba = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)
        depth = depth_from_buffer(np.asarray(depth, np.float32).reshape(cam.height, cam.width), cam)
        obs = Observation(np.ascontiguousarray(rgba[:, :, :3]), depth, None, None)
        if semantic:
            seg = np.asarray(seg, np.int64).reshape(cam.height, cam.width)
            body = seg & ((1 << 24) - 1)
            body[seg < 0] = -1
            inst = self._inst_lut[np.clip(body + 1, 0, len(self._inst_lut) - 1)]
            obs.instance = inst.astype(np.int32)
            obs.semantic = self._sem_lut[inst]
        return obs



MAX_SCAN_SHAPES = 8192


class BulletScanRenderer(BulletRenderer):
    """A scan in pybullet (TinyRenderer, or EGL on a GPU node): one visual shape per material and instance,
    because pybullet takes one texture per shape and segments by body. Flat-shaded as habitat is (ambient 1,
    no diffuse or specular light). Faces of one vertex colour share a shape of that colour (our exported
    houses: exact); where that would make more than MAX_SCAN_SHAPES shapes (a phone scan's PLY, painted by
    vertex colours) each shape takes its faces' mean colour, and only the ray caster draws it right."""

    def _build(self) -> None:
        m = self.house.mesh
        inst = m.face_instance if m.face_instance is not None else np.zeros(m.n_faces, np.int32)
        key = m.face_material.astype(np.int64) * (int(inst.max()) + 1) + inst
        if m.colors is not None:  # faces of one colour (a part's side, light baked in) share a shape
            rgb = np.rint(m.colors[m.faces[:, 0], :3] * 255).astype(np.int64)
            with_colour = np.unique(key * (1 << 24) + (rgb[:, 0] << 16) + (rgb[:, 1] << 8) + rgb[:, 2], return_inverse=True)[1]
            if with_colour.max() < MAX_SCAN_SHAPES:
                key = with_colour
        order = np.argsort(key, kind="stable")
        cuts = np.flatnonzero(np.diff(key[order])) + 1
        for faces in np.split(order, cuts):
            mat = m.materials[int(m.face_material[faces[0]])]
            rgba = np.asarray(mat.base_color, float).copy()
            if m.colors is not None:
                rgba[:3] *= m.colors[m.faces[faces]].reshape(-1, 4)[:, :3].mean(axis=0)
            vs = self.p.createVisualShape(self.p.GEOM_MESH, fileName=str(_obj_file(m, faces)), physicsClientId=self.client)
            body = self.p.createMultiBody(0, -1, vs, physicsClientId=self.client)
            kw = {"textureUniqueId": self._load_texture(_png_file(mat.texture))} if mat.texture is not None else {}
            self.p.changeVisualShape(body, -1, rgbaColor=rgba.tolist(), physicsClientId=self.client, **kw)
            self._instance_of_body[body] = int(inst[faces[0]])

    def _set_camera_matrices(self) -> None:
        self._proj = projection_matrix(self.cfg.camera)
        self._light = dict(lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0, shadow=0)

    def _update_visibility(self, pose: AgentPose) -> None:
        pass  # a scan has no doorways to cull through

    def _floor_z(self, pose: AgentPose) -> float:
        return self.house.floor_height_at(pose.x, pose.y)


def _obj_file(mesh, faces: np.ndarray) -> Path:
    """The faces as a Wavefront OBJ (unshared vertices, uv in OBJ's v-up convention)."""
    v = mesh.positions[mesh.faces[faces]].reshape(-1, 3)
    uv = mesh.uv[mesh.faces[faces]].reshape(-1, 2) if mesh.uv is not None else np.zeros((len(v), 2), np.float32)
    uv = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])
    idx = np.arange(1, len(v) + 1).reshape(-1, 3)

    def write(path: Path) -> None:
        with open(path, "w") as f:
            np.savetxt(f, v, fmt="v %.5f %.5f %.5f")
            np.savetxt(f, uv, fmt="vt %.5f %.5f")
            np.savetxt(f, np.repeat(idx, 2, axis=1), fmt="f %d/%d %d/%d %d/%d")

    digest = hashlib.sha1(v.tobytes() + uv.tobytes()).hexdigest()
    return cached_file(digest, ".obj", write)


def _png_file(image: np.ndarray) -> Path:
    import cv2

    def write(path: Path) -> None:
        cv2.imwrite(str(path), np.ascontiguousarray(image[:, :, 2::-1]))

    return cached_file(hashlib.sha1(image.tobytes()).hexdigest() + str(image.shape), ".png", write)


_EGL_PROBE = """
import sys, importlib.util, pybullet as p
c = p.connect(p.DIRECT)
spec = importlib.util.find_spec("eglRenderer")
if spec is None or p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=c) < 0:
    sys.exit(3)
p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=[1, 1, 1], physicsClientId=c), physicsClientId=c)
w, h, rgb, depth, seg = p.getCameraImage(8, 8, renderer=p.ER_BULLET_HARDWARE_OPENGL, physicsClientId=c)
sys.exit(0 if w == 8 else 4)
"""
_egl_ok: bool | None = None


def egl_works() -> bool:
    """Whether pybullet's EGL renderer works here; probed once per process in a child process, because a
    missing EGL driver can crash the process that loads the plugin."""
    global _egl_ok
    if _egl_ok is None:
        import subprocess
        import sys

        try:
            res = subprocess.run([sys.executable, "-c", _EGL_PROBE], capture_output=True, timeout=60)
            _egl_ok = res.returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            _egl_ok = False
    return _egl_ok
