"""The renderers: the ray caster draws procedural houses as TinyRenderer does, TinyRenderer draws scans as
the ray caster does, and a KTX2-textured scan shows its texture texel for texel."""

import math
from pathlib import Path

import numpy as np
import pytest

from pixnav_cli.config import with_overrides
from pixnav_cli.sim.camera import AgentPose, unproject
from pixnav_cli.sim.house import generate_house
from pixnav_cli.sim.render_ray import RayRenderer
from pixnav_cli.sim.roundtrip import psnr
from pixnav_cli.sim.scan.basis import decode_texture, encode_ktx2, find_basisu
from pixnav_cli.sim.scan.gltf import write_glb
from pixnav_cli.sim.scan.mesh import MeshMaterial
from pixnav_cli.sim.scan.raycast import PIXEL_SAMPLE_OFFSET
from pixnav_cli.sim.scan.scan import ScanFiles, load_scan
from pixnav_cli.sim.world import World
from tests.sim.scan.conftest import use_dev_basisu
from tests.sim.scan.meshes import floor, named, quad

FIXTURES = Path(__file__).parent / "fixtures" / "basis"


def _backend(cfg, name: str):
    return with_overrides(cfg, **{"render.backend": name})


def test_ray_renderer_draws_a_house_as_tinyrenderer_does(cfg):
    house = generate_house("test", 3, cfg.scene)
    with World(house, _backend(cfg, "ray")) as ray, World(house, _backend(cfg, "tiny")) as tiny:
        assert isinstance(ray.renderer, RayRenderer) and not isinstance(tiny.renderer, RayRenderer)
        rng = np.random.default_rng(0)
        ps = []
        for _ in range(6):
            xy = ray.navgrid.sample(rng)
            pose = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)),
                             math.radians(float(rng.uniform(-30, 20))))
            a, b = ray.render(pose=pose), tiny.render(pose=pose)
            ps.append(psnr(a.rgb, b.rgb))
            assert (a.instance == b.instance).mean() >= 0.99
            assert (a.semantic == b.semantic).mean() >= 0.99
            assert np.median(np.abs(a.depth - b.depth)) < 1e-3
    assert np.mean(ps) >= 35.0, ps


# ------------------------------------------------------------------------------------------ textured scans
POSTER_X, HALF_W, TOP = 1.0, 1.2, 1.76  # a 2.4 m wide poster at x = 1, from the floor to 1.76 m, facing -x


def _poster_scan(folder: Path, texture: np.ndarray, ktx2_encoder):
    """`folder`/wall.basis.glb: a floor, and a poster of `texture` (as `ktx2_encoder` writes it) whose uv (0, 0)
    is its top-left corner seen from -x."""
    c = [(POSTER_X, HALF_W, TOP), (POSTER_X, -HALF_W, TOP), (POSTER_X, -HALF_W, 0.0), (POSTER_X, HALF_W, 0.0)]
    poster = quad(c, (-1, 0, 0), uv=[(0, 0), (1, 0), (1, 1), (0, 1)],
                  material=MeshMaterial("poster", texture=texture))
    mesh = named(floor=floor(-2, -2, 3, 2), poster=poster)
    mesh.uv = np.concatenate([np.zeros((4, 2), np.float32), poster.uv])
    mesh.materials = [MeshMaterial("floor"), poster.materials[0]]
    mesh.face_material = np.array([0, 0, 1, 1], np.int32)
    path = folder / "wall.basis.glb"  # HM3D's name for KTX2-textured scans (z up)
    write_glb(mesh, path, up="z", ktx2_encoder=ktx2_encoder)
    return path


def _check_poster(cfg, path: Path, expected: np.ndarray):
    """Render the poster face-on filling the view; every pixel is the texel at its uv."""
    scan = load_scan(ScanFiles.beside(path), cfg, "test", 0)
    assert scan.mesh.materials[1].texture.shape == expected.shape
    pose = AgentPose(0.3, 0.0, 0.0, 0.0)
    with World(scan, cfg) as world:
        assert isinstance(world.renderer, RayRenderer)
        obs = world.render(pose=pose)
    H, W = obs.depth.shape
    np.testing.assert_allclose(obs.depth, POSTER_X - pose.x, atol=1e-4)  # all poster, face on
    xs, ys = np.meshgrid(np.arange(W) + PIXEL_SAMPLE_OFFSET[0], np.arange(H) + PIXEL_SAMPLE_OFFSET[1])
    p = unproject(np.column_stack([xs.ravel(), ys.ravel()]), obs.depth.ravel(), pose, cfg.camera)
    u, v = (HALF_W - p[:, 1]) / (2 * HALF_W), (TOP - p[:, 2]) / TOP
    th, tw = expected.shape[:2]
    fu, fv = u * tw, v * th
    col, row = np.floor(fu).astype(int), np.floor(fv).astype(int)
    clear = (np.abs(fu - np.rint(fu)) > 0.02) & (np.abs(fv - np.rint(fv)) > 0.02)  # not on a texel edge
    assert clear.mean() > 0.8
    want = expected[row[clear], col[clear]].astype(int)
    got = obs.rgb.reshape(-1, 3)[clear].astype(int)
    assert np.abs(got - want).max() <= 2
    return obs


@pytest.mark.parametrize("name", ["etc1s_srgb_mips.ktx2", "uastc_odd.ktx2"])
def test_a_ktx2_textured_scan_renders_its_texture(cfg, scan_cache, tmp_path, name):
    data = (FIXTURES / name).read_bytes()
    texture = decode_texture(data)
    path = _poster_scan(tmp_path, texture, lambda rgb: data)
    obs = _check_poster(cfg, path, texture)
    if name.startswith("etc1s"):  # quadrants red, green / blue, white: red at the top left of the view
        np.testing.assert_allclose(obs.rgb[5, 5], (255, 0, 0), atol=4)
        np.testing.assert_allclose(obs.rgb[-5, -5], (255, 255, 255), atol=4)


def test_a_basisu_encoded_scan_renders_its_texture(cfg, scan_cache, tmp_path, monkeypatch):
    use_dev_basisu(monkeypatch)
    if find_basisu() is None:
        pytest.skip("no basisu encoder (see basis.ENCODER_FIX)")
    rng = np.random.default_rng(3)
    texture = np.kron(rng.integers(0, 256, (3, 4, 3)), np.ones((4, 4, 1))).astype(np.uint8)  # 12 x 16, 4x4 blocks
    written = []

    def encoder(rgb):
        written.append(encode_ktx2(rgb, uastc=True))
        return written[-1]

    path = _poster_scan(tmp_path, texture, encoder)
    assert len(written) == 1
    decoded = decode_texture(written[0])
    assert np.abs(decoded.astype(int) - texture).mean() < 8  # UASTC keeps flat blocks close
    _check_poster(cfg, path, decoded)


def test_tinyrenderer_draws_a_scan_as_the_ray_caster_does(cfg, exported):
    """One pybullet shape per material, instance and colour, flat-shaded: the same pixels as the rays."""
    from pixnav_cli.sim.bullet import BulletScanRenderer
    from pixnav_cli.sim.scenes import load_scene

    folder, split, indices = exported
    scans = with_overrides(cfg, **{"scene.source": "scans", "scene.scans": str(folder)})
    scan = load_scene(scans, split, indices[0])
    rng = np.random.default_rng(3)
    with World(scan, scans) as ray, World(scan, _backend(scans, "tiny")) as tiny:
        assert isinstance(ray.renderer, RayRenderer) and isinstance(tiny.renderer, BulletScanRenderer)
        for _ in range(3):
            xy = ray.navgrid.sample(rng)
            pose = AgentPose(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)), 0.0)
            a, b = ray.render(pose=pose), tiny.render(pose=pose)
            assert psnr(a.rgb, b.rgb) >= 40.0
            assert (a.semantic == b.semantic).mean() >= 0.995
