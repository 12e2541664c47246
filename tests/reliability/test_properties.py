"""Property-based tests where inputs are open-ended: the `--set` parser, config values, number flags,
and the store's commit rule. Any input gives a valid result or one PixnavError, never another exception."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pixnav_cli.cli.common import parse_numbers, parse_pixel
from pixnav_cli.config import PixnavConfig, load_config
from pixnav_cli.config.loader import parse_set
from pixnav_cli.data.store import committed_ends
from pixnav_cli.errors import ConfigError, PixnavError, StoreError

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _leaf_keys(model=PixnavConfig, prefix="") -> list[str]:
    from pydantic import BaseModel

    keys = []
    for name, info in model.model_fields.items():
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            keys += _leaf_keys(ann, f"{prefix}{name}.")
        else:
            keys.append(f"{prefix}{name}")
    return keys


KEYS = _leaf_keys()
YAML_VALUES = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda f: {math.inf: ".inf", -math.inf: "-.inf"}.get(f, repr(f))),
    st.sampled_from(["true", "false", "null", "~", "[]", "{}", "[1, 2]", "[0.4, 1.3]", "'x'", "auto", "paper", ".nan"]),
    st.text(max_size=12),
)


@FAST
@given(st.text(max_size=40))
def test_parse_set_takes_any_text(item):
    try:
        key, _value = parse_set(item)
    except ConfigError as exc:
        assert "KEY=VALUE" in str(exc)
    else:
        assert "=" in item and key == item.split("=", 1)[0].strip()


@FAST
@given(st.sampled_from(KEYS), YAML_VALUES)
def test_any_value_for_any_key_is_a_valid_config_or_one_config_error(key, value):
    try:
        cfg = load_config(None, [f"{key}={value}"])
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    # what was accepted survives the JSON that workers and stores receive, unchanged
    again = PixnavConfig.model_validate_json(cfg.model_dump_json())
    assert again == cfg


@FAST
@given(st.sampled_from([k for k in KEYS if not k.startswith(("robot.backend", "robot.camera", "planner.grounding"))]),
       st.booleans())
def test_a_boolean_is_never_read_as_a_number(key, flag):
    try:
        cfg = load_config(None, [f"{key}={str(flag).lower()}"])
    except ConfigError:
        return
    node = cfg
    for part in key.split("."):
        node = getattr(node, part)
    assert isinstance(node, bool) or not isinstance(node, int | float), f"{key}={flag} became {node!r}"


@FAST
@given(st.text(max_size=30))
def test_number_flags_take_any_text(text):
    try:
        values = parse_numbers(text, "--pose", 3)
    except PixnavError as exc:
        assert "--pose" in str(exc)
    else:
        assert len(values) == 3 and all(math.isfinite(v) for v in values)


@FAST
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2))
def test_pixels_are_two_finite_numbers(xy):
    text = ",".join(repr(v) for v in xy)
    if all(math.isfinite(v) for v in xy):
        assert parse_pixel(text) == (xy[0], xy[1])
    else:
        with pytest.raises(PixnavError, match="finite"):
            parse_pixel(text)


@FAST
@given(st.lists(st.integers(1, 20), min_size=0, max_size=12), st.integers(0, 4), st.booleans(), st.integers(0, 5))
def test_commit_rule_keeps_exactly_the_committed_prefix(lengths, tail, chunk_missing, leftover_frames):
    """Old stores: episode ends = cumulative lengths, then a tail an interrupted commit can leave (zeros or
    rows in a missing chunk). The committed prefix is kept when frames past it exist; otherwise refused."""
    ends = np.cumsum(lengths).astype(np.int64)
    raw = np.concatenate([ends, np.zeros(tail, np.int64)])
    rows = len(ends) if chunk_missing else len(raw)
    frames = int(ends[-1]) if len(ends) else 0
    data_rows = frames + leftover_frames
    try:
        got = committed_ends(raw, rows, data_rows, "s.zarr")
    except StoreError:
        assert tail and leftover_frames == 0
        return
    np.testing.assert_array_equal(got, ends)
    assert not tail or leftover_frames > 0
