"""The optional extras in pyproject.toml: each installs what its name and its install hints promise, and no more."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# what each runtime extra is for: the packages `pip install 'pixnav-cli[NAME]'` must bring, and only those
EXTRAS = {
    "create3": {"irobot-edu-sdk"},
    "ros2": {"websockets"},
    "oakd": {"depthai"},
    "tensorboard": {"tensorboard"},
    "wandb": {"wandb"},
    "s3": {"s3fs"},
    "ray": {"ray"},
}
HARDWARE_ONLY = {"depthai"}  # needs a camera's driver stack; the tests fake it (tests/fakes)


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower()


def _extras() -> dict[str, set[str]]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return {k: {_name(r) for r in v} for k, v in meta["project"]["optional-dependencies"].items()}


def test_each_extra_brings_what_it_is_named_for_and_nothing_else():
    extras = _extras()
    assert {k: v for k, v in extras.items() if k != "dev"} == EXTRAS


def test_the_dev_extra_installs_every_runtime_extra_the_tests_exercise():
    dev = _extras()["dev"]
    for name, packages in EXTRAS.items():
        assert packages - HARDWARE_ONLY <= dev, f"dev lacks the {name} extra's {packages - dev}"


def test_every_install_hint_in_the_code_names_an_existing_extra():
    hinted = set()
    for path in (ROOT / "src").rglob("*.py"):
        text = path.read_text()
        hinted |= set(re.findall(r"pixnav-cli\[(\w+)\]", text))
        hinted |= set(re.findall(r"missing_extra\([^,()]+,\s*\"(\w+)\"\)", text))
    assert hinted, "no install hint found: the patterns above no longer match the code"
    assert hinted <= set(_extras()), f"hints name extras that do not exist: {hinted - set(_extras())}"
