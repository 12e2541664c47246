"""Errors users can act on.

Every error pixnav raises on purpose is a :class:`PixnavError` whose message says what went wrong *and*
how to fix it. Only the CLI turns them into a one-line red message and exit code 2; anywhere else they
are ordinary exceptions.
"""

import difflib
from collections.abc import Iterable


class PixnavError(Exception):
    """Base class: the message is shown to the user verbatim, so it must name the fix."""


class ConfigError(PixnavError):
    """A configuration key or value is invalid."""


class InputError(PixnavError):
    """A user-supplied file, pixel, or argument is unusable."""


class StoreError(PixnavError):
    """A dataset store is missing, corrupt, foreign, or incompatible with the run."""


class CheckpointError(PixnavError):
    """A policy checkpoint is missing, corrupt, or incompatible."""


class SimulatorError(PixnavError):
    """The simulator could not build or render a scene."""


class LLMError(PixnavError):
    """An LLM/VLM endpoint could not be reached or gave an unusable answer."""


class RobotError(PixnavError):
    """A robot or camera backend failed (missing SDK, lost connection, stalled frames)."""


def missing_extra(package: str, extra: str) -> PixnavError:
    """Error for an optional dependency that is not installed."""
    return PixnavError(f"{package} is not installed: pip install 'pixnav-cli[{extra}]'")


def check_resume_force(resume: bool, force: bool) -> None:
    """`--resume` continues what is there and `--force` deletes it: both at once is a mistake, not a choice."""
    if resume and force:
        raise InputError("--resume and --force contradict each other: --resume continues what is there, --force starts over; keep one")


def unknown_name(what: str, name: object, known: Iterable[object], *, source: str = "", also: str = "") -> str:
    """The one line for a misspelled name, with every name it could be and the nearest one:
    `unknown --planner 'prir': did you mean 'prior'? use one of llm, prior, random`. `source` follows the name
    (" (from run.yaml)"), `also` the list (", or a checkpoint (...)")."""
    names = [str(n) for n in known]
    near = difflib.get_close_matches(str(name), names, n=1)
    hint = f"did you mean '{near[0]}'? " if near else ""
    shown = str(name) if str(name).isprintable() else repr(str(name))[1:-1]  # a newline would break the one line
    return f"unknown {what} '{shown}'{source}: {hint}use one of {', '.join(names)}{also}"


def set_form_error(item: str, following: str | None = None) -> ConfigError:
    """`--set camera.hfov_deg 90` (the value apart, or no '='): the error shows the form that works.
    `following` is the word typed after the item, if it looks like the value that lost its '='."""
    key, _, value = item.strip().partition(" ")
    value = value.strip() or following or "VALUE"
    return ConfigError(f"--set takes KEY=VALUE: --set {key or 'KEY'}={value}")
