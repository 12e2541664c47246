"""Config section for zero-shot object navigation (`pixnav eval --task objectnav`, `--task planner`).

The protocol keys (`protocol`, `viewpoint_radius_m`, `max_steps`) and the success radius the protocol
implies are written into every results file; docs/objectnav.md explains them.
"""

from typing import Literal

from pydantic import Field, field_validator

from pixnav_cli.config.sim import Section

#: the six ObjectNav goal categories (as sim.semantics.OBJECTNAV_CATEGORIES; repeated so config stays import-light)
OBJECTNAV_TARGETS: tuple[str, ...] = ("bed", "chair", "sofa", "toilet", "tv_monitor", "plant")

#: success radius around the viewpoints, metres, per protocol
PROTOCOL_SUCCESS_M: dict[str, float] = {"habitat": 0.1, "pixnav-official": 1.0}


class ObjectNavConfig(Section):
    split: Literal["train", "val", "test"] = Field("val", description="House split episodes are drawn from (--split)")
    seed: int = Field(0, ge=0, description="Base seed: episode k is a pure function of (split, seed, k) (--seed)")
    episodes: int = Field(200, ge=1, description="Episodes (--episodes)")
    houses: int = Field(50, ge=1, description="Distinct houses of the split episodes are drawn from (--houses)")
    targets: list[str] = Field(
        list(OBJECTNAV_TARGETS), min_length=1, description="Goal categories an episode may ask for (among those present in its house)"
    )
    protocol: Literal["habitat", "pixnav-official"] = Field(
        "habitat",
        description="habitat: Stop within 0.1 m of a viewpoint; pixnav-official: Stop within 1.0 m (the public "
        "PixNav benchmark's success_distance) (--protocol)",
    )
    viewpoint_radius_m: float = Field(
        1.0, gt=0.0, le=3.0, description="Viewpoints: navigable points within this distance of an instance's footprint, metres"
    )
    min_start_geodesic_m: float = Field(
        1.0, ge=0.0, description="Episodes start at least this far (geodesic) from the nearest viewpoint, metres"
    )
    max_steps: int = Field(500, ge=1, le=5000, description="Most actions per episode, panorama turns and Stop included (--max-steps)")
    policy_steps: int = Field(
        64, ge=1, le=512, description="Most actions the low-level policy gets per pixel goal before the agent replans"
    )
    revisit_radius_m: float = Field(
        1.0, ge=0.0, le=5.0,
        description="View memory: an exploration goal this close to a place the robot already stood is withheld "
        "from the planner and it is asked again without that view, metres (0 turns the memory off)",
    )
    confirm_stop_fraction: float = Field(
        0.08, ge=0.0, le=1.0,
        description="Before Stop at a target in sight, look again: the robot's current frame must show the target "
        "over at least this fraction of the image, by the episode's perception (the segmenter for learned, the "
        "simulator's labels for sim; vlm is not checked). Otherwise the sighting is rejected, its place "
        "remembered (a later sighting within objectnav.revisit_radius_m of it is withheld like a visited "
        "place) and the search goes on. 0 turns the check off (not in the paper; 0.08 chosen on val episodes of seed 1: every "
        "successful Stop there showed its target over >= 9.6 % of the frame)",
    )
    planner: Literal["llm", "prior", "random", "frontier"] = Field(
        "prior",
        description="llm: the LLM clusters rooms and plans; prior: object-room priors, no model; random: a random "
        "view's floor when the target is not in sight; frontier: the nearest frontier of a depth occupancy map, "
        "no model and no priors (--planner)",
    )
    episodes_file: str | None = Field(
        None, description="A habitat ObjectNav dataset ({split}.json.gz) to run instead of sampling episodes; needs "
                          "scene.source=scans; objectnav.episodes caps how many of its episodes run (--episodes-file)",
    )
    sample_attempts: int = Field(8, ge=1, le=100, description="Sampler retries (new random stream and house) before an episode slot is given up")
    workers: int = Field(1, ge=0, le=256, description="Worker processes; 0 means one per CPU core (--workers)")
    max_videos: int = Field(4, ge=0, description="Episode videos written with --videos (--max-videos)")
    video_fps: int = Field(8, ge=1, le=60, description="Frames per second of episode videos")
    planner_panoramas: int = Field(100, ge=1, description="--task planner: panoramas scored (--episodes)")
    planner_baselines: list[Literal["geometric", "llm"]] = Field(
        ["geometric"], min_length=1, description="--task planner: cluster stages scored, geometric (adjacent views) and/or llm (--planner)"
    )

    @field_validator("targets")
    @classmethod
    def _known_targets(cls, value: list[str]) -> list[str]:
        bad = [v for v in value if v not in OBJECTNAV_TARGETS]
        if bad:
            raise ValueError(f"unknown target {bad[0]!r}: use any of {', '.join(OBJECTNAV_TARGETS)}")
        return list(dict.fromkeys(value))

    @property
    def success_distance_m(self) -> float:
        return PROTOCOL_SUCCESS_M[self.protocol]
