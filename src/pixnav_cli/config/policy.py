"""Config sections for the PixNav policy network (`model`) and its training (`train`).

Model sizes come from a preset (`paper`, `small`, `tiny`); any size field left at null takes the preset's
value, so `--set model.preset=small --set model.n_layer=3` changes only the depth. The concrete sizes are
resolved by `pixnav_cli.policy.model.PixNavSizes.from_section`.
"""

from typing import Literal

from pydantic import Field, model_validator

from pixnav_cli.config.sim import Section

#: sizes per preset; `paper` follows the PixNav paper and its public code (about 54.5M parameters)
MODEL_PRESETS: dict[str, dict] = {
    "paper": dict(
        resnet_width=64, d_goal=256, d_model=768, n_head=4, n_layer=4, d_ffn=2048, input_width=160, input_height=120
    ),
    "small": dict(
        resnet_width=16, d_goal=64, d_model=192, n_head=4, n_layer=3, d_ffn=512, input_width=96, input_height=72
    ),
    "tiny": dict(
        resnet_width=8, d_goal=32, d_model=96, n_head=2, n_layer=2, d_ffn=192, input_width=64, input_height=48
    ),
}


class RunnerOptions(Section):
    forbid_ahead_after_collision: bool = Field(
        True, description="Mask MoveAhead on the step right after a collision (as the public PixNav code does)"
    )
    step_budget: int = Field(
        64, ge=1, le=4096, description="Force Stop on this step (1-based) of an episode; at most model.max_steps"
    )
    stop_max_distance: float | None = Field(
        None, ge=0.0, le=4096.0,
        description="Not in the paper: mask Stop while the distance head predicts more than this many steps to go "
                    "(null = never; needs a distance head)",
    )
    stop_max_range_m: float | None = Field(
        None, ge=0.0, le=100.0,
        description="Not in the paper: mask Stop while the metric head (model.metric_heads) predicts the goal farther "
                    "than this many metres (null = never; needs the metric head)",
    )
    stop_reckoned_fraction: float | None = Field(
        None, ge=0.0, le=1.0,
        description="Not in the paper: mask Stop while the dead-reckoned goal guess (odometry.goal_guess from the "
                    "first frame, then the executed actions) is farther than this fraction of its first range; "
                    "for a goal at or above the horizon, until 1 m is walked (null = never)",
    )
    stop_ahead_steps: int | None = Field(
        None, ge=0, le=16,
        description="Not in the paper: when the model first chooses Stop, move ahead up to this many steps "
                    "(ending early at a bump), then Stop (null or 0 = Stop at once)",
    )
    stop_handover_fraction: float | None = Field(
        None, ge=0.0, le=1.0,
        description="Not in the paper: when the model chooses Stop while the dead-reckoned goal guess is farther than "
                    "this fraction of its first range (for a goal at or above the horizon: before 1 m is walked), the "
                    "goal-guess walk (odometry.GuessWalker) takes the rest of the episode instead of the Stop "
                    "(null = never)",
    )
    walk_from_depth: bool | None = Field(
        None,
        description="Not in the paper: for a model with model.depth_input, the goal-guess walk (handover_after, "
                    "stop_handover_fraction) and the reckoning gates place the goal at the goal pixel's measured depth in "
                    "the first frame (odometry.goal_from_depth, as the heuristic-depth baseline) instead of on the floor "
                    "plane; the model's own dead-reckoning input stays the floor-plane one it was trained with (null = off)",
    )
    walk_within_m: float | None = Field(
        None, ge=0.0, le=100.0,
        description="Not in the paper: when the goal-guess walk's goal (the floor-plane guess, or with walk_from_depth "
                    "the measured one) lies within this many metres in the first frame, the walk takes the whole episode "
                    "and the model only watches; a fixed-range guess (a goal at or above the horizon) never counts as "
                    "within (null = never)",
    )
    walk_bump_stop: int | None = Field(
        None, ge=0, le=64,
        description="Not in the paper: the goal-guess walk (odometry.GuessWalker: the heuristic policy, and a "
                    "model's walk after handover_after) Stops at a bump with this many earlier bumps within 0.3 m "
                    "of it, dead-reckoned (0 = never; null = each policy's own: the heuristic's 3, chosen on train "
                    "houses, and a checkpoint's stored value, off in the shipped file)",
    )
    stop_module: str | None = Field(
        None,
        description="Not in the paper (issue #29's lever; L2Stop): a Stop module file (scripts/stop_module.py, "
                    "pixnav_cli.policy.stopper); when the model chooses Stop, the Stop is masked while the module gives "
                    "'the goal is within reach' a probability below stop_module_min_p (null = no module)",
    )
    stop_module_min_p: float | None = Field(
        None, ge=0.0, le=1.0,
        description="Not in the paper: the Stop module's probability below which the model's Stop is masked (null = 0.5)",
    )
    depth_estimator: str | None = Field(
        None,
        description="Not in the paper (issue #29's frozen-features lever): for a model with model.depth_input, a depth "
                    "estimator file (scripts/depth_estimator.py, pixnav_cli.policy.monodepth) run on each RGB frame gives "
                    "the depth planes (and walk_from_depth's measured goal) instead of a depth camera, so the policy needs "
                    "RGB only; a model trained with it set trains on the estimator's planes (null = a depth camera)",
    )
    handover_after: int | None = Field(
        None, ge=2, le=64,
        description="Not in the paper: when the last this many actions moved the robot nowhere (no MoveAhead that "
                    "did not bump: the model is lost, dithers or keeps bumping), hand the rest of the episode to the "
                    "heuristic's walk to the dead-reckoned goal guess (odometry.GuessWalker) (null = never)",
    )


#: RunnerOptions fields not in the paper (about Stop, handing over and the walk): a run's config overrides a checkpoint's when set
RUN_OPTIONS = ("stop_max_distance", "stop_max_range_m", "stop_reckoned_fraction", "stop_ahead_steps", "handover_after",
               "stop_handover_fraction", "walk_from_depth", "walk_within_m", "walk_bump_stop", "stop_module", "stop_module_min_p",
               "depth_estimator")


class ModelConfig(Section):
    preset: Literal["paper", "small", "tiny"] = Field("paper", description="Size preset; null size fields take its values")
    goal_delta_px: int = Field(2, ge=0, le=64, description="Goal mask half-size: the mask is 1 within +-delta pixels of the goal pixel")
    resnet_width: int | None = Field(None, ge=4, le=256, description="ResNet-18 stem width, channels (64 in the paper); null = preset")
    d_goal: int | None = Field(None, ge=4, le=2048, description="Goal feature size concatenated to each observation token; null = preset")
    d_model: int | None = Field(None, ge=8, le=4096, description="Decoder width, features; null = preset")
    n_head: int | None = Field(None, ge=1, le=64, description="Attention heads; null = preset")
    n_layer: int | None = Field(None, ge=1, le=48, description="Decoder layers; null = preset")
    d_ffn: int | None = Field(None, ge=8, le=16384, description="Decoder feed-forward width, features; null = preset")
    input_width: int | None = Field(None, ge=16, le=1280, description="Width frames are resized to inside the model, pixels; null = preset")
    input_height: int | None = Field(None, ge=16, le=960, description="Height frames are resized to inside the model, pixels; null = preset")
    dropout: float = Field(0.1, ge=0.0, lt=1.0, description="Dropout in the decoder (0.1 as in torch's TransformerDecoderLayer)")
    max_steps: int = Field(64, ge=2, le=4096, description="Longest episode the model attends over, steps (learned positions)")
    use_tracking: bool = Field(True, description="Train and run the tracking head (off: the --no-tracking ablation)")
    use_distance: bool = Field(True, description="Train and run the temporal-distance head (off: --no-distance)")
    use_fusion: bool = Field(True, description="Concatenate the goal feature to every observation token (off: --no-fusion)")
    goal_coords: bool = Field(
        False,
        description="Not in the paper: add x/y coordinate planes (CoordConv) to the goal encoder's input so the goal's "
        "position survives its global pooling; helps small models trained on little data",
    )
    goal_mask: Literal["box", "gaussian"] = Field(
        "box",
        description="How the goal pixel enters: 'box' (the paper: 1 within +-goal_delta_px, drawn at the camera "
        "resolution) or 'gaussian' (not in the paper: a heatmap of goal_sigma_px drawn at the model's input size)",
    )
    goal_sigma_px: float = Field(4.0, gt=0.0, le=64.0, description="Gaussian goal heatmap sigma, camera pixels (goal_mask=gaussian)")
    early_fusion: bool = Field(
        False,
        description="Not in the paper: the observation encoder sees each frame stacked with the goal frame and goal mask "
        "(7 channels), so it can compare them pixel by pixel instead of through one pooled goal vector",
    )
    keypoints: int = Field(
        0, ge=0, le=256,
        description="Not in the paper: add this many spatial-softmax keypoints (expected x, y of learned maps on the "
        "stride-8 features) to the observation feature; 0 = global average pooling only, as in the paper",
    )
    prev_action: bool = Field(
        False,
        description="Not in the paper: add an embedding of the previous action to each decoder token, so the model "
        "can integrate its own motion (dead reckoning) while the goal is out of view",
    )
    dead_reckoning: bool = Field(
        False,
        description="Not in the paper: add the dead-reckoned goal vector to each decoder token (the goal pixel placed on "
        "the floor plane from the camera calibration, then moved by the robot's own executed actions; pixnav_cli.odometry, "
        "what the heuristic walks by). No depth, map or true pose",
    )
    metric_heads: bool = Field(
        False,
        description="Not in the paper (Marza et al., arXiv 2107.06011): a head trained on simulator truth for the goal's "
        "floor-plane range (metres) and bearing in the robot frame, on every token (train.metric_weight); the runner "
        "can gate Stop on its range (model.runner.stop_max_range_m)",
    )
    action_between_frames: bool = Field(
        False,
        description="Not in the paper (Ye et al., arXiv 2007.04561): an auxiliary head that tells, from the observation "
        "features of two consecutive frames, which action was executed between them (a MoveAhead that bumped is its own "
        "class; train.between_weight); training only, inference never runs it",
    )
    depth_head: bool = Field(
        False,
        description="Not in the paper (Mirowski et al., arXiv 1611.03673): an auxiliary head that predicts each frame's "
        "coarse log depth from the observation encoder's stride-8 map (train.depth_weight); the labels are rendered at "
        "the stored poses (cached in the run directory), so training needs simulated stores; inference never runs it "
        "and the policy's input stays RGB",
    )
    depth_input: bool = Field(
        False,
        description="Not in the paper (the pretrained-rgbd lever): each frame's depth (metres, log-normalised) is a fourth "
        "input plane of the observation encoder, and the goal frame's of the goal encoder; such a policy needs depth "
        "frames at inference (the simulator renders them; `pixnav drive` has no depth source and refuses it). Training "
        "renders the planes at the stored poses (cached in the run directory)",
    )
    runner: RunnerOptions = Field(default_factory=RunnerOptions, description="Step-by-step inference options")

    @model_validator(mode="after")
    def _check(self) -> "ModelConfig":
        if self.runner.step_budget > self.max_steps:
            raise ValueError("model.runner.step_budget must not exceed model.max_steps (set either with --set)")
        sizes = self.sizes()
        if sizes["d_model"] % sizes["n_head"]:
            raise ValueError(f"model.d_model ({sizes['d_model']}) must be divisible by model.n_head ({sizes['n_head']})")
        if self.use_fusion and sizes["d_goal"] >= sizes["d_model"]:
            raise ValueError(f"model.d_goal ({sizes['d_goal']}) must be smaller than model.d_model ({sizes['d_model']}) with goal fusion")
        return self

    def sizes(self) -> dict:
        """The preset's sizes with every non-null size field of this section applied."""
        sizes = dict(MODEL_PRESETS[self.preset])
        for key in sizes:
            value = getattr(self, key)
            if value is not None:
                sizes[key] = value
        return sizes


class TrainConfig(Section):
    lr: float = Field(3e-4, gt=0.0, le=1.0, description="Peak AdamW learning rate")
    weight_decay: float = Field(0.01, ge=0.0, le=1.0, description="AdamW weight decay (matrices only, not norms/biases)")
    warmup_steps: int = Field(100, ge=0, description="Linear warmup, optimizer steps")
    steps: int = Field(20000, ge=1, description="Total optimizer steps; the learning rate decays to min_lr_ratio*lr by then (cosine)")
    min_lr_ratio: float = Field(0.1, ge=0.0, le=1.0, description="Final learning rate as a fraction of lr")
    batch_size: int = Field(8, ge=1, le=4096, description="Episodes per optimizer step (per process under torchrun)")
    grad_clip: float = Field(1.0, ge=0.0, description="Clip the gradient norm to this; 0 turns clipping off")
    tracking_weight: float = Field(1.0, ge=0.0, description="Weight of MSE(tracking) in the loss (normalised image coordinates)")
    distance_weight: float = Field(0.1, ge=0.0, description="Weight of MSE(distance in steps) in the loss (the paper's /10)")
    metric_weight: float = Field(
        1.0, ge=0.0, description="Weight of the metric head's loss (model.metric_heads): MSE of the range / 5 m plus MSE "
                                 "of the bearing's (sin, cos)")
    between_weight: float = Field(
        0.5, ge=0.0, description="Weight of the action-between-frames loss (model.action_between_frames): cross-entropy")
    depth_weight: float = Field(
        1.0, ge=0.0, description="Weight of the depth loss (model.depth_head): L1 of log depth in metres on the encoder's grid")
    wrong_stop_weight: float = Field(
        1.0, ge=1.0, le=1000.0,
        description="Not in the paper (issue #29's lever): weight of the action loss at the last step of a DAgger episode "
                    "the learner ended with a Stop where the expert would go on (its 'not here' label); 1 = no extra weight")
    seed: int = Field(0, ge=0, description="Seed for init, data order and dropout")
    num_workers: int = Field(0, ge=0, le=64, description="DataLoader worker processes (0 reads in the training process)")
    device: Literal["auto", "cpu", "cuda"] = Field("auto", description="Where to train: auto picks cuda when available")
    amp: bool = Field(True, description="bf16 autocast and channels_last on a GPU (ignored on the CPU)")
    val_interval: int = Field(500, ge=0, description="Validate on --val every this many steps; 0 only at the end")
    checkpoint_interval: int = Field(1000, ge=1, description="Write last.* every this many steps (and at the end)")
    log_interval: int = Field(10, ge=1, description="Append a line to metrics.jsonl every this many steps")
    logger: Literal["auto", "tensorboard", "wandb", "none"] = Field(
        "auto", description="Where curves go besides metrics.jsonl: TensorBoard event files in the run directory "
                            "('auto': when the tensorboard package is installed), Weights & Biases, or nowhere else",
    )
    val_pictures: int = Field(4, ge=0, le=32, description="Validation episodes drawn with predicted vs true tracks at each validation (TensorBoard/W&B images)")
    val_episodes: int = Field(256, ge=1, description="Episodes of --val used per validation")
    episodes: int | None = Field(
        None, ge=1, description="Train on only the first this many episodes of the first --data store (data-scale "
        "ablations); null = all"
    )
    init_from: str | None = Field(
        None,
        description="Start from this checkpoint's weights (same model config; a fresh optimizer and schedule), for "
        "example to fine-tune after a DAgger round; null = random init",
    )
    cache_frames: bool = Field(
        False,
        description="Decode every frame once, resize it to the model's input size and keep it in RAM (input_width x "
        "input_height x 3 bytes a frame) so training never waits for the store; same pixels as reading from disk",
    )
    prefetch: Literal["auto", "on", "off"] = Field(
        "auto",
        description="Collate and augment the next batch in a background thread while the model steps (num_workers=0 "
        "only). auto: on when torch uses fewer threads than there are cores (a free core for the thread)",
    )
    position_offsets: bool = Field(
        False,
        description="Not in the paper: start each training episode's learned positions at a random step in "
        "[0, model.max_steps - its length], so Stop cannot be keyed to the step number (inference starts at 0)",
    )
    random_shift: float = Field(
        0.0, ge=0.0, le=0.25,
        description="Not in the paper (DrQ/RAD): shift every frame by up to this fraction of its size, whole pixels with "
        "edges replicated, the goal pixel and tracking labels moved alike; 0 turns it off",
    )
    augment: float = Field(
        0.0, ge=0.0, le=0.8,
        description="Not in the paper: photometric jitter per episode (brightness and contrast +-augment, colour gain "
        "+-0.3*augment), the same for the goal frame and every observation; 0 turns it off",
    )
