"""ObjectNav success rules, written into every results file.

`habitat` (the default, Habitat's ObjectNav challenge): success needs the agent's own Stop with the
geodesic distance to the nearest viewpoint below 0.1 m. `pixnav-official`: the public PixNav benchmark's
setting, the same rule with `success_distance = 1.0` m. Both cap an episode at `max_steps` actions
(panorama turns, camera levelling and Stop included). SPL uses l = geodesic from the start to the nearest
viewpoint and p = the path walked.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from pixnav_cli.config import PixnavConfig
from pixnav_cli.evaluation.protocol import EvalProtocol


@dataclass(frozen=True)
class ObjectNavProtocol:
    name: str  # habitat | pixnav-official
    success_distance_m: float  # to the nearest viewpoint, geodesic; success needs distance < this
    viewpoint_radius_m: float
    max_steps: int
    policy_steps: int  # actions per pixel goal before a replan

    @classmethod
    def from_config(cls, cfg: PixnavConfig) -> ObjectNavProtocol:
        o = cfg.objectnav
        return cls(o.protocol, o.success_distance_m, o.viewpoint_radius_m, o.max_steps, o.policy_steps)

    def success(self, stopped: bool, distance_m: float) -> bool:
        """Habitat's Success measure: Stop called and distance_to_goal < success_distance."""
        return bool(stopped) and distance_m < self.success_distance_m

    def to_dict(self) -> dict:
        return {**asdict(self), "stop_required": True}

    def policy_protocol(self, cfg: PixnavConfig) -> EvalProtocol:
        """The pixel-goal protocol the low-level policy is built with (its collision rule; no forced stop)."""
        return EvalProtocol(name="objectnav-subgoal", success_distance_m=cfg.gen.success_distance_m, stop_required=True,
                        strict_inequality=False, max_steps=self.policy_steps, forced_stop_step=None,
                        forbid_ahead_after_collision=cfg.eval.forbid_ahead_after_collision)
