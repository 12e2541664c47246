"""Config section for expert-trajectory generation (`pixnav gen`)."""

from typing import Literal

from pydantic import Field, model_validator

from pixnav_cli.config.sim import Section


class GenConfig(Section):
    episodes: int = Field(1000, ge=1, description="Episodes to generate")
    workers: int = Field(0, ge=0, le=256, description="Worker processes; 0 means one per CPU core")
    seed: int = Field(0, ge=0, description="Base seed: episode i uses a seed derived from (seed, i)")
    min_geodesic_m: float = Field(0.5, ge=0.0, description="Shortest allowed start-to-goal geodesic distance, metres")
    max_geodesic_m: float = Field(6.0, gt=0.0, description="Longest allowed start-to-goal geodesic distance, metres")
    success_distance_m: float = Field(1.0, gt=0.0, le=3.0, description="Expert stops within this geodesic distance of the goal point, metres")
    stop_margin_m: float = Field(
        0.25, ge=0.0, le=1.0, description="The expert stops this far inside the success distance, metres (slack for a learned policy)"
    )
    max_steps: int = Field(64, ge=2, le=512, description="Longest episode, steps (including the final Stop)")
    too_long: Literal["discard", "truncate"] = Field("discard", description="What to do with an episode longer than max_steps")
    episodes_per_house: int = Field(20, ge=1, description="Consecutive episodes that share one house (house builds are costly)")
    houses: int = Field(200, ge=1, description="Number of distinct houses in the split to draw from")
    max_pixel_tries: int = Field(30, ge=1, description="Goal pixels tried per start pose before drawing a new start")
    codec: Literal["zstd", "lz4", "none"] = Field("zstd", description="Compressor for data/rgb")
    codec_level: int | None = Field(
        None, ge=1, le=22,
        description="Compression level of data/rgb; null = the codec's default (zstd 3, lz4 5). zstd 1-22: higher "
                    "is smaller and slower to write, not to read (zstd 9: about 15 % smaller, about 1 ms more of "
                    "the writer's CPU a frame; docs/dataset.md, Codecs); lz4 1-9",
    )
    flush_frames: int = Field(
        2048, ge=1,
        description="Commit buffered episodes to disk once they hold this many frames (smaller: less lost on a kill; "
                    "each commit rewrites the partly filled chunk of every array, so 256 cost 7 % of 2-worker speed)",
    )
    chunk_frames: int = Field(64, ge=1, le=4096, description="Frames per data/rgb chunk")
    relabel_with: str | None = Field(
        None,
        description="DAgger: a checkpoint (path or shipped name) that drives each episode while the expert labels every "
        "state it visits (docs/policy.md); null = the expert drives (behaviour cloning data)",
    )
    relabel_beta: float = Field(
        0.0, ge=0.0, le=1.0,
        description="DAgger mixing: chance that a step executes the expert's action instead of the learner's (gen.relabel_with)",
    )
    camera_height_range_m: tuple[float, float] | None = Field(
        None,
        description="Camera randomisation: draw each episode's camera height uniformly in [lo, hi] metres "
        "(for example [0.4, 1.3]); null keeps camera.height_m for every episode",
    )
    camera_hfov_range_deg: tuple[float, float] | None = Field(
        None,
        description="Camera randomisation: draw each episode's horizontal FOV uniformly in [lo, hi] degrees "
        "(for example [60, 100]); null keeps camera.hfov_deg",
    )

    @model_validator(mode="after")
    def _check(self) -> "GenConfig":
        if self.stop_margin_m >= self.success_distance_m:
            raise ValueError("gen.stop_margin_m must be smaller than gen.success_distance_m")
        if self.min_geodesic_m >= self.max_geodesic_m:
            raise ValueError("gen.min_geodesic_m must be smaller than gen.max_geodesic_m")
        if self.codec_level is not None and (self.codec == "none" or (self.codec == "lz4" and self.codec_level > 9)):
            raise ValueError(f"gen.codec_level {self.codec_level} does not apply to gen.codec {self.codec}: zstd takes 1-22, "
                             "lz4 1-9, none no level (drop --set gen.codec_level)")
        for name, (lo_ok, hi_ok) in (("camera_height_range_m", (0.05, 2.5)), ("camera_hfov_range_deg", (20.0, 150.0))):
            rng = getattr(self, name)
            if rng is not None and not (lo_ok <= rng[0] <= rng[1] <= hi_ok):
                raise ValueError(f"gen.{name} must be [lo, hi] with {lo_ok} <= lo <= hi <= {hi_ok} (set it with --set gen.{name}=[lo,hi])")
        return self
