"""The rules of an evaluation episode, written into every results file.

`strict` (the default) is the paper's definition: an episode succeeds only if the agent calls Stop
within `success_distance_m` (geodesic) of the goal. `pixnav-official` is the rule of the public PixNav
evaluation code: the agent is forced to Stop on step 32 and succeeds if its final distance is below the
radius, whether or not it stopped by itself. docs/evaluation.md compares the two.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from pixnav_cli.config import PixnavConfig


@dataclass(frozen=True)
class EvalProtocol:
    name: str  # strict | pixnav-official
    success_distance_m: float
    stop_required: bool  # success needs a Stop action of the agent's own
    strict_inequality: bool  # success if distance < radius (official) rather than <= (strict)
    max_steps: int  # most actions per episode, Stop included
    forced_stop_step: int | None  # Stop replaces the policy's action on this action (1-based); None: never
    forbid_ahead_after_collision: bool  # learned policies: MoveAhead masked right after a collision

    @classmethod
    def from_config(cls, cfg: PixnavConfig) -> EvalProtocol:
        e = cfg.eval
        official = e.protocol == "pixnav-official"
        return cls(
            name=e.protocol,
            success_distance_m=e.success_distance_m,
            stop_required=not official,
            strict_inequality=official,
            max_steps=e.max_steps,
            forced_stop_step=min(e.official_stop_step, e.max_steps) if official else None,
            forbid_ahead_after_collision=e.forbid_ahead_after_collision,
        )

    def success(self, stopped: bool, final_geodesic_m: float) -> bool:
        if self.stop_required and not stopped:
            return False
        if self.strict_inequality:
            return final_geodesic_m < self.success_distance_m
        return final_geodesic_m <= self.success_distance_m

    def to_dict(self) -> dict:
        return asdict(self)
