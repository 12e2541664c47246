import torch

from pixnav_cli.policy.augment import augment_batch, shift_batch


def _batch(B=3, T=4, H=120, W=160, h=48, w=64):
    g = torch.Generator().manual_seed(0)
    return {"goal_rgb": torch.randint(0, 255, (B, H, W, 3), dtype=torch.uint8, generator=g),
            "goal_pixel": torch.tensor([[80.0, 60.0]] * B),
            "rgb": torch.randint(0, 255, (B, T, h, w, 3), dtype=torch.uint8, generator=g),
            "track": torch.tensor([32.0 / (w - 1), 24.0 / (h - 1)]).expand(B, T, 2).clone()}


def test_a_shift_moves_each_frame_and_its_label_together():
    b = _batch()
    s = shift_batch(b, seed=1, step=2, fraction=0.06)
    for i in range(3):  # the goal pixel's colour is where the shifted goal pixel now points
        x, y = b["goal_pixel"][i].long().tolist()
        sx, sy = s["goal_pixel"][i].long().tolist()
        assert torch.equal(s["goal_rgb"][i, sy, sx], b["goal_rgb"][i, y, x])
    moved = 0
    for i in range(3):
        for t in range(4):
            x, y = (b["track"][i, t] * torch.tensor([63.0, 47.0])).round().long().tolist()
            sx, sy = (s["track"][i, t] * torch.tensor([63.0, 47.0])).round().long().tolist()
            assert torch.equal(s["rgb"][i, t, sy, sx], b["rgb"][i, t, y, x])
            moved += (sx, sy) != (x, y)
    assert moved > 6  # frames get their own shifts
    assert max(abs(sx - 80) for sx in s["goal_pixel"][:, 0].tolist()) <= round(0.06 * 160)


def test_shifts_are_a_function_of_seed_and_step_and_zero_is_off():
    b = _batch()
    assert shift_batch(b, 0, 0, 0.0) is b and augment_batch(b, 0, 0, 0.0) is b
    one, two = shift_batch(b, 3, 5, 0.1), shift_batch(b, 3, 5, 0.1)
    assert all(torch.equal(one[k], two[k]) for k in b)
    assert not torch.equal(one["rgb"], shift_batch(b, 3, 6, 0.1)["rgb"])


def test_position_offsets_fit_each_episode_inside_max_steps_and_move_the_outputs():
    from pixnav_cli.config import PixnavConfig, with_overrides
    from pixnav_cli.policy.augment import offset_positions
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes

    valid = torch.zeros(64, 10, dtype=torch.bool)
    lengths = torch.randint(1, 11, (64,), generator=torch.Generator().manual_seed(0))
    for b, n in enumerate(lengths.tolist()):
        valid[b, :n] = True
    t0 = offset_positions({"valid": valid}, seed=0, step=1, max_steps=12)["t0"]
    assert (t0 >= 0).all() and (t0 + lengths <= 12).all() and len(set(t0.tolist())) > 3
    cfg = with_overrides(PixnavConfig(), **{"model.preset": "tiny", "model.max_steps": 12, "model.runner.step_budget": 12})
    torch.manual_seed(0)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model)).eval()
    b = _batch(B=2, T=4)
    with torch.no_grad():
        zero = model(b["goal_rgb"], b["goal_pixel"], b["rgb"])["action_logits"]
        same = model(b["goal_rgb"], b["goal_pixel"], b["rgb"], t0=torch.zeros(2, dtype=torch.long))["action_logits"]
        moved = model(b["goal_rgb"], b["goal_pixel"], b["rgb"], t0=torch.tensor([0, 5]))["action_logits"]
    torch.testing.assert_close(zero, same)
    torch.testing.assert_close(moved[0], zero[0])
    assert not torch.allclose(moved[1], zero[1])


def test_position_offsets_train_on_padded_batches(stores, tiny_cfg):
    """Episodes shorter than the batch's longest are padded; their offsets may push padding past max_steps."""
    from pixnav_cli.config import with_overrides
    from pixnav_cli.policy.augment import offset_positions
    from pixnav_cli.policy.dataset import EpisodeDataset, collate_episodes
    from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes
    from pixnav_cli.policy.train import forward_batch, policy_loss

    cfg = with_overrides(tiny_cfg, **{"model.max_steps": 8, "model.runner.step_budget": 8})
    ds = EpisodeDataset(stores[0], max_steps=8)
    batch = collate_episodes([ds[i] for i in range(8)])
    assert batch["valid"].sum(1).min() < batch["valid"].shape[1]  # some padding
    torch.manual_seed(0)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    for step in range(5):
        b = offset_positions(batch, seed=0, step=step, max_steps=8)
        loss, _ = policy_loss(forward_batch(model, b), b, cfg.train, 160, 120)
        assert torch.isfinite(loss)
