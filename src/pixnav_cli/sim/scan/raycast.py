"""An Embree ray caster for triangle meshes: RGB, z-depth and instance ids in the camera conventions of
:mod:`pixnav_cli.sim.camera`, so its images line up pixel for pixel with pybullet's.

TinyRenderer pays for every triangle it rasterises (at 160x120 on one core, one textured mesh: 107
frames/s at 25k triangles, 44 at 100k, 13 at 400k); a ray query through Embree's BVH costs almost the same
at any triangle count, so scans render here (``bench/render.py`` measures both). Shading is flat, as in
habitat: a pixel is its face's material colour times the texture's nearest texel times the interpolated
vertex colour (where a light was baked in, it is in that colour). Nothing is lit at render time.
"""

from __future__ import annotations

import numpy as np

from pixnav_cli.errors import SimulatorError
from pixnav_cli.sim.camera import AgentPose, Intrinsics, camera_pose
from pixnav_cli.sim.scan.mesh import SceneMesh

BACKGROUND_RGB = (255, 255, 255)  # what pybullet's TinyRenderer leaves where nothing is drawn
#: where TinyRenderer samples pixel (x, y), relative to the pinhole of :mod:`pixnav_cli.sim.camera`: half a pixel
#: left and down. Measured on 8 views of a house at 160x120 and 320x240: with this offset the ray caster's RGB
#: matches TinyRenderer's at 42.6 dB PSNR and 99.87 % of instance pixels; without it 28.7 dB and 99.2 %. Both
#: renderers sample the same points, so a policy trained on one sees the same images from the other.
PIXEL_SAMPLE_OFFSET = (-0.5, 0.5)


def _embree_scene(positions: np.ndarray, faces: np.ndarray):
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError as e:  # pragma: no cover - a core dependency
        raise SimulatorError(f"the ray caster needs embreex ({e}): pip install 'embreex>=4.3'") from None
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(positions, np.float32), np.ascontiguousarray(faces, np.int32))
    return scene


class RayCaster:
    """Ray queries on one mesh; ``hits(origins, dirs, max_t)`` -> (t, face, u, v), face -1 for a miss."""

    def __init__(self, mesh: SceneMesh):
        if mesh.n_faces == 0:
            raise SimulatorError("the scene mesh has no triangles: check the scan file")
        self.mesh = mesh
        self._scene = _embree_scene(mesh.positions, mesh.faces)
        self._normals = mesh.face_normals().astype(np.float32)

    def hits(self, origins: np.ndarray, dirs: np.ndarray, max_t: np.ndarray | float | None = None):
        o = np.require(np.reshape(origins, (-1, 3)), np.float32, ["C", "W"])  # embree wants writable buffers
        d = np.require(np.reshape(dirs, (-1, 3)), np.float32, ["C", "W"])
        kw = {}
        if max_t is not None:
            kw["dists"] = np.require(np.broadcast_to(np.asarray(max_t, np.float32), (len(o),)), np.float32, ["C", "W"])
        r = self._scene.run(o, d, output=1, **kw)
        return r["tfar"], r["primID"], r["u"], r["v"]

    def face_normals(self, faces: np.ndarray) -> np.ndarray:
        return self._normals[faces]


class MeshShader:
    """Per-face shading data packed once, so a frame is two gathers and a few multiply-adds.

    Per face: the colour (material colour times vertex colours, 0-255) and the uv at its first corner and
    their differences to the other two corners (a value at barycentrics (u, v) is ``c0 + u*d1 + v*d2``),
    and where its texture sits in one flat texel atlas (untextured faces point at one white texel)."""

    def __init__(self, mesh: SceneMesh):
        f = mesh.faces
        F = len(f)
        base = np.stack([m.base_color for m in mesh.materials])[mesh.face_material].astype(np.float32)  # (F, 4)
        col = np.broadcast_to(base[:, None, :3] * 255.0, (F, 3, 3))
        if mesh.colors is not None:
            col = col * mesh.colors[f][..., :3]
        uv = mesh.uv[f] if mesh.uv is not None else np.zeros((F, 3, 2), np.float32)
        self.pack = np.concatenate(
            [col[:, 0], col[:, 1] - col[:, 0], col[:, 2] - col[:, 0], uv[:, 0], uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]],
            axis=1,
        ).astype(np.float32)  # (F, 15)
        atlas = [np.full((1, 3), 255, np.uint8)]  # texel 0: white, for untextured faces
        per_mat = []
        off = 1
        for m in mesh.materials:
            if m.texture is None:
                per_mat.append((0, 1, 1))
                continue
            t = np.ascontiguousarray(m.texture[..., :3], np.uint8)
            per_mat.append((off, t.shape[0], t.shape[1]))
            atlas.append(t.reshape(-1, 3))
            off += t.shape[0] * t.shape[1]
        self.atlas = np.concatenate(atlas)
        self.face_tex = np.array(per_mat, np.int64).reshape(-1, 3)[mesh.face_material]  # (F, 3) offset, H, W

    def shade(self, face: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(N, 3) float RGB in [0, 255] of hits on `face` (all >= 0) at barycentrics (u, v)."""
        P = self.pack[face]  # (N, 15)
        u = u[:, None]
        v = v[:, None]
        rgb = P[:, 0:3] + u * P[:, 3:6] + v * P[:, 6:9]
        uv = P[:, 9:11] + u * P[:, 11:13] + v * P[:, 13:15]
        uv -= np.floor(uv)  # REPEAT
        T = self.face_tex[face]  # (N, 3)
        row = np.minimum((uv[:, 1] * T[:, 1]).astype(np.int64), T[:, 1] - 1)
        col = np.minimum((uv[:, 0] * T[:, 2]).astype(np.int64), T[:, 2] - 1)
        texel = self.atlas[T[:, 0] + row * T[:, 2] + col]  # (N, 3) uint8, nearest texel
        return rgb * (texel * np.float32(1 / 255))


TRANSFER_MIN_FRACTION = 0.99
_TRANSFER_TOL_M = 1e-3


def transfer_instances(visual: RayCaster, semantic: RayCaster, instances: np.ndarray) -> np.ndarray | None:
    """Each visual face's instance from the semantic face at its centroid, when the two meshes are the same
    surfaces (HM3D's are: at least TRANSFER_MIN_FRACTION of the centroids lie on a semantic face, within
    1 mm); else None, and the renderer casts a second ray per pixel into the semantic mesh."""
    m = visual.mesh
    c = m.positions[m.faces].mean(axis=1)
    n = visual.face_normals(np.arange(m.n_faces))
    out = np.zeros(m.n_faces, np.int32)
    found = np.zeros(m.n_faces, bool)
    for sign in (1.0, -1.0):  # from in front of the face, then from behind it
        todo = np.flatnonzero(~found)
        o = c[todo] + sign * 0.005 * n[todo]
        t, face, _, _ = semantic.hits(o, -sign * n[todo], 0.01)
        ok = (face >= 0) & (np.abs(t - 0.005) <= _TRANSFER_TOL_M)
        out[todo[ok]] = instances[face[ok]]
        found[todo[ok]] = True
    return out if found.mean() >= TRANSFER_MIN_FRACTION else None


class MeshRenderer:
    """Renders a :class:`SceneMesh` from an agent pose: ``render(pose, camera_cfg, semantic)`` ->
    (rgb (H, W, 3) uint8, depth (H, W) float32 metres, instance (H, W) int32 or None)."""

    def __init__(self, mesh: SceneMesh, semantic_mesh: SceneMesh | None = None, transfer: bool = True):
        self.caster = RayCaster(mesh)
        self.shader = MeshShader(mesh)
        self.face_instance = mesh.face_instance if mesh.face_instance is not None else np.zeros(mesh.n_faces, np.int32)
        self.semantic_caster = None
        self.semantic_instance = None
        if semantic_mesh is not None:
            caster = RayCaster(semantic_mesh)
            moved = transfer_instances(self.caster, caster, semantic_mesh.face_instance) if transfer else None
            if moved is not None:  # the same surfaces: one cast per frame gives both
                self.face_instance = moved
            else:
                self.semantic_caster, self.semantic_instance = caster, semantic_mesh.face_instance
        self._rays: dict[tuple, np.ndarray] = {}

    def _camera_rays(self, camera_cfg) -> np.ndarray:
        """(H*W, 3) camera-frame directions with unit z, one through each pixel's sample point."""
        key = (camera_cfg.width, camera_cfg.height, camera_cfg.hfov_deg)
        if key not in self._rays:
            K = Intrinsics.from_config(camera_cfg)
            xs, ys = np.meshgrid(np.arange(K.width) + PIXEL_SAMPLE_OFFSET[0], np.arange(K.height) + PIXEL_SAMPLE_OFFSET[1])
            self._rays[key] = np.stack([(xs - K.cx) / K.fx, (ys - K.cy) / K.fy, np.ones_like(xs, float)], -1).reshape(-1, 3)
        return self._rays[key]

    def render(self, pose: AgentPose, camera_cfg, semantic: bool = True, z_offset: float = 0.0):
        """`z_offset`: the floor's height under the agent (the camera is ``camera_cfg.height_m`` above it)."""
        H, W = int(camera_cfg.height), int(camera_cfg.width)
        near, far = float(camera_cfg.near_m), float(camera_cfg.far_m)
        t, R = camera_pose(pose, camera_cfg, z_offset)
        d = self._camera_rays(camera_cfg) @ R.T  # world directions whose forward component is 1
        o = t + near * d  # start on the near plane, as a rasteriser clips there
        tf, face, u, v = self.caster.hits(o, d, far - near)
        hit = face >= 0
        depth = np.full(H * W, far, np.float32)
        depth[hit] = tf[hit] + near
        rgb = np.empty((H * W, 3), np.float32)
        rgb[:] = BACKGROUND_RGB
        rgb[hit] = self.shader.shade(face[hit], u[hit], v[hit])
        rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(H, W, 3)
        instance = None
        if semantic:
            instance = np.zeros(H * W, np.int32)
            if self.semantic_caster is None:
                instance[hit] = self.face_instance[face[hit]]
            else:
                _, sface, _, _ = self.semantic_caster.hits(o, d, far - near)
                shit = sface >= 0
                instance[shit] = self.semantic_instance[sface[shit]]
            instance = instance.reshape(H, W)
        return rgb, depth.reshape(H, W), instance
