import json

import pytest
import torch
from safetensors.torch import save_file

from pixnav_cli.config import with_overrides
from pixnav_cli.errors import CheckpointError
from pixnav_cli.policy import checkpoint as ckpt_mod
from pixnav_cli.policy.checkpoint import (
    checkpoint_hash,
    export_checkpoint,
    load_checkpoint,
    read_header,
    resolve_checkpoint,
    save_checkpoint,
)
from pixnav_cli.policy.model import PixNavPolicy, PixNavSizes


def test_checkpoint_round_trips_weights_config_and_meta(tiny_cfg, tmp_path):
    cfg = with_overrides(tiny_cfg, **{"model.use_distance": False, "camera.hfov_deg": 90})
    torch.manual_seed(3)
    model = PixNavPolicy(PixNavSizes.from_section(cfg.model))
    model.obs_encoder.bn1.running_mean.add_(0.5)  # buffers travel too
    path = save_checkpoint(tmp_path / "run" / "best", model, cfg, {"step": 12, "val": {"loss": 0.5}})
    assert path == tmp_path / "run" / "best.safetensors"
    loaded, cfg2, meta = load_checkpoint(tmp_path / "run" / "best")
    assert cfg2 == cfg and meta["step"] == 12 and meta["val"]["loss"] == 0.5
    assert not loaded.training and loaded.distance_head is None
    for (k, a), (_, b) in zip(model.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(a, b), k
    sidecar = json.loads((tmp_path / "run" / "best.json").read_text())
    assert sidecar["sha256"] == checkpoint_hash(path) and sidecar["config"]["camera"]["hfov_deg"] == 90
    assert len(checkpoint_hash(path)) == 64


def test_hash_depends_on_weights_only(tiny_cfg, tmp_path):
    torch.manual_seed(0)
    model = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model))
    a = save_checkpoint(tmp_path / "a", model, tiny_cfg, {"step": 1})
    b = save_checkpoint(tmp_path / "b", model, tiny_cfg, {"step": 2})
    assert checkpoint_hash(a) == checkpoint_hash(b)
    with torch.no_grad():
        model.action_head.bias.add_(1e-3)
    assert checkpoint_hash(save_checkpoint(tmp_path / "c", model, tiny_cfg)) != checkpoint_hash(a)


def test_resolve_checkpoint_understands_dirs_stems_and_names_the_fix(tiny_cfg, tmp_path):
    model = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model))
    save_checkpoint(tmp_path / "last", model, tiny_cfg)
    assert resolve_checkpoint(tmp_path) == tmp_path / "last.safetensors"
    save_checkpoint(tmp_path / "best", model, tiny_cfg)
    assert resolve_checkpoint(tmp_path) == tmp_path / "best.safetensors"
    assert resolve_checkpoint(tmp_path / "last") == tmp_path / "last.safetensors"
    with pytest.raises(CheckpointError, match="pixnav train"):
        resolve_checkpoint(tmp_path / "nope.safetensors")
    with pytest.raises(CheckpointError, match="known names: pretrained"):
        resolve_checkpoint("no-such-model")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CheckpointError, match="no best.safetensors or last.safetensors"):
        resolve_checkpoint(tmp_path / "empty")


def test_foreign_and_corrupt_files_are_refused(tmp_path):
    save_file({"w": torch.zeros(2)}, str(tmp_path / "foreign.safetensors"))
    with pytest.raises(CheckpointError, match="not a pixnav policy checkpoint"):
        load_checkpoint(tmp_path / "foreign.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        load_checkpoint(tmp_path / "junk.safetensors")



def test_export_writes_one_file_with_the_same_weights_and_the_overrides(tiny_cfg, tmp_path):
    torch.manual_seed(1)
    model = PixNavPolicy(PixNavSizes.from_section(tiny_cfg.model))
    src = save_checkpoint(tmp_path / "run" / "best", model, tiny_cfg, {"step": 7})
    out = export_checkpoint(tmp_path / "run", tmp_path / "ship" / "skill.safetensors", **{"model.runner.stop_ahead_steps": 2})
    assert sorted(p.name for p in out.parent.iterdir()) == ["skill.safetensors"]  # no sidecar, no temp file
    assert checkpoint_hash(out) == checkpoint_hash(src)
    cfg, meta = read_header(out)
    assert cfg.model.runner.stop_ahead_steps == 2 and meta["step"] == 7
    assert meta["exported_from"] == {"path": str(src), "sha256": checkpoint_hash(src),
                                     "overrides": {"model.runner.stop_ahead_steps": 2}}
    again = export_checkpoint(out, tmp_path / "ship2" / "skill.safetensors", **{"model.runner.handover_after": 8})
    cfg, meta = read_header(again)  # an export of an export keeps the earlier overrides and the lineage
    assert (cfg.model.runner.stop_ahead_steps, cfg.model.runner.handover_after) == (2, 8)
    assert meta["exported_from"]["path"] == str(out) and meta["exported_from"]["previous"]["path"] == str(src)
    with pytest.raises(CheckpointError, match="must end in .safetensors"):
        export_checkpoint(src, tmp_path / "skill.bin")


def test_the_shipped_pretrained_skill_loads_and_a_missing_one_names_the_fix(monkeypatch, tmp_path):
    path = resolve_checkpoint("pretrained")
    assert path.name == "pretrained.safetensors" and path.parent.name == "assets"
    assert path.stat().st_size < 20 * 2**20  # the package limit for shipped weights
    model, cfg, meta = load_checkpoint("pretrained")
    assert (cfg.model.runner.stop_ahead_steps, cfg.model.runner.handover_after) == (2, 8)
    assert meta["exported_from"]["sha256"] == checkpoint_hash(path)
    monkeypatch.setattr(ckpt_mod, "pretrained_path", lambda name: None)  # an install without the file
    with pytest.raises(CheckpointError, match="make pretrained"):
        resolve_checkpoint("pretrained")


def test_a_misspelled_policy_name_lists_every_name_and_the_nearest():
    from pixnav_cli.policy.registry import check_policy_name

    with pytest.raises(CheckpointError, match="unknown policy 'heurstic': did you mean 'heuristic'.*expert, heuristic, heuristic-depth, heuristic-map, random, pretrained"):
        check_policy_name("heurstic")
    with pytest.raises(CheckpointError, match="unknown policy 'zzz': use one of"):
        check_policy_name("zzz")
    check_policy_name("expert")
