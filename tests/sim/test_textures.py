import numpy as np

from pixnav_cli.sim.elements import Material
from pixnav_cli.sim.textures import SIZE, period_m, texture_file, texture_image


def test_textures_are_deterministic_and_distinct(tmp_path, monkeypatch):
    monkeypatch.setenv("PIXNAV_CACHE_DIR", str(tmp_path))
    imgs = {}
    for kind in ("wood", "tile", "carpet", "paint", "stripes"):
        m = Material(kind, (0.6, 0.4, 0.3), (0.4, 0.3, 0.2), 0.5, seed=3)
        img = texture_image(m)
        assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8
        assert np.array_equal(img, texture_image(m))
        path = texture_file(m)
        assert path.is_file() and path.parent.parent == tmp_path and texture_file(m) == path
        assert period_m(m) > 0
        imgs[kind] = img
    kinds = list(imgs)
    for i, a in enumerate(kinds):
        for b in kinds[i + 1 :]:
            assert not np.array_equal(imgs[a], imgs[b])
    other = texture_image(Material("wood", (0.6, 0.4, 0.3), (0.4, 0.3, 0.2), 0.5, seed=4))
    assert not np.array_equal(other, imgs["wood"])
