import pytest
import torch

from pixnav_cli.config import PixnavConfig, with_overrides
from pixnav_cli.config.policy import ModelConfig
from pixnav_cli.errors import ConfigError
from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes, goal_mask


def build(preset="tiny", **kw):
    return PixNavPolicy(PixNavSizes.from_section(ModelConfig(preset=preset, **kw)))


def test_paper_preset_has_the_paper_parameter_count():
    model = build("paper")
    n = model.num_params()
    print(f"paper preset: {n:,} parameters")
    assert abs(n - 54.5e6) / 54.5e6 < 0.03
    d = model.cfg
    assert (d.d_model, d.n_head, d.n_layer, d.d_ffn, d.d_goal, d.resnet_width) == (768, 4, 4, 2048, 256, 64)
    assert model.goal_encoder.conv1.in_channels == 4 and model.obs_encoder.conv1.in_channels == 3


def test_presets_shrink_and_fields_override_the_preset():
    assert build("tiny").num_params() < build("small").num_params() < 20e6
    m = build("tiny", n_layer=3, d_model=64, d_goal=16)
    assert len(m.blocks) == 3 and m.cfg.d_model == 64 and m.cfg.d_obs == 48


def test_forward_shapes_on_raw_uint8_frames_of_any_size():
    model = build("tiny").eval()
    B, T = 2, 5
    for h, w in [(120, 160), (60, 80)]:
        rgb = torch.randint(0, 255, (B, T, h, w, 3), dtype=torch.uint8)
        out = model(rgb[:, 0], torch.tensor([[10.0, 20.0], [30.0, 5.0]]), rgb)
        assert out["action_logits"].shape == (B, T, 6)
        assert out["track"].shape == (B, T, 2) and out["distance"].shape == (B, T)


def test_ablation_switches_remove_heads_and_fusion():
    m = build("tiny", use_tracking=False, use_distance=False, use_fusion=False).eval()
    rgb = torch.randint(0, 255, (1, 3, 120, 160, 3), dtype=torch.uint8)
    out = m(rgb[:, 0], torch.tensor([[80.0, 60.0]]), rgb)
    assert set(out) == {"action_logits"}
    assert m.cfg.d_obs == m.cfg.d_model  # the observation token is not concatenated with the goal


def test_padding_does_not_change_valid_outputs():
    model = build("tiny").eval()
    rgb = torch.randint(0, 255, (1, 6, 120, 160, 3), dtype=torch.uint8)
    padded = torch.cat([rgb, torch.zeros(1, 3, 120, 160, 3, dtype=torch.uint8)], 1)
    valid = torch.tensor([[True] * 6 + [False] * 3])
    gp = torch.tensor([[50.0, 40.0]])
    with torch.no_grad():
        a = model(rgb[:, 0], gp, rgb)["action_logits"]
        b = model(rgb[:, 0], gp, padded, valid)["action_logits"][:, :6]
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_goal_mask_is_a_box_of_plus_minus_delta_pixels():
    m = goal_mask(torch.tensor([[10.0, 5.0], [0.0, 0.0]]), 12, 16, delta=2)
    assert m.shape == (2, 1, 12, 16)
    assert m[0].sum() == 25 and m[0, 0, 5, 10] == 1 and m[0, 0, 5, 13] == 0 and m[0, 0, 3, 8] == 1
    assert m[1].sum() == 9  # clipped at the image corner


def test_runner_budget_cannot_exceed_max_steps():
    with pytest.raises(ConfigError, match="step_budget"):
        with_overrides(PixnavConfig(), **{"model.max_steps": 32})


def test_inconsistent_sizes_are_refused_naming_the_keys():
    with pytest.raises(ConfigError, match="model.n_head"):
        with_overrides(PixnavConfig(), **{"model.preset": "tiny", "model.n_head": 5})
    with pytest.raises(ConfigError, match="model.d_goal"):
        with_overrides(PixnavConfig(), **{"model.preset": "tiny", "model.d_goal": 96})


def test_goal_coords_make_the_goal_feature_depend_on_where_the_goal_is():
    torch.manual_seed(0)
    m = build("tiny", goal_coords=True).eval()
    assert m.goal_encoder.conv1.in_channels == 6
    flat = torch.full((2, 120, 160, 3), 128, dtype=torch.uint8)  # a blank frame: only the mask says where
    with torch.no_grad():
        f = m.encode_goal(m.goal_planes(flat, torch.tensor([[20.0, 60.0], [140.0, 60.0]])))
    assert (f[0] - f[1]).abs().max() > 1e-3


def test_gaussian_heatmap_peaks_at_the_goal_pixel_at_the_model_input_size():
    from pixnav_cli.policy.model import goal_heatmap

    heat = goal_heatmap(torch.tensor([[80.0, 30.0], [0.0, 119.0]]), (120, 160), (48, 64), sigma_px=4.0)
    assert heat.shape == (2, 1, 48, 64)
    peak = [divmod(int(h.argmax()), 64) for h in heat[:, 0]]  # (row, col)
    # (x + 0.5) * 64 / 160 - 0.5: x=80 -> 31.7, y=30 -> 11.75; the corner stays in the corner
    assert peak == [(12, 32), (47, 0)]
    assert float(heat.max()) <= 1.0


@pytest.mark.parametrize("overrides", [{"early_fusion": True}, {"early_fusion": True, "keypoints": 8, "goal_mask": "gaussian"}])
def test_early_fusion_makes_each_observation_depend_on_the_goal_pixel(overrides):
    torch.manual_seed(0)
    m = build("tiny", **overrides).eval()
    assert m.obs_encoder.conv1.in_channels == 7
    frame = torch.randint(0, 255, (1, 120, 160, 3), dtype=torch.uint8)
    with torch.no_grad():
        a, b = (m.encode_frames(frame, m.goal_planes(frame, torch.tensor([xy]))) for xy in ([20.0, 60.0], [140.0, 60.0]))
    assert (a - b).abs().max() > 1e-3
