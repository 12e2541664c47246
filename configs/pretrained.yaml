# The recipe of the shipped `pretrained` skill (docs/policy.md, "Model card"): the tiny preset with the
# named departures from the paper that made it learn on two CPU cores. Used by `make pretrained`, which adds
# model.dead_reckoning before DAgger round 3 and packages the result with two runner options, both not in
# the paper and chosen on val (docs/policy.md): model.runner.stop_ahead_steps: 2 (up to two MoveAhead after
# the model's first Stop) and model.runner.handover_after: 8 (after 8 actions that moved the robot nowhere,
# the heuristic's dead-reckoned walk finishes the episode).
model:
  preset: tiny
  early_fusion: true      # not in the paper: each observation stacked with the goal frame and mask
  goal_mask: gaussian     # not in the paper: heatmap drawn at the model's input size
  goal_sigma_px: 8.0
  keypoints: 16           # not in the paper: spatial-softmax keypoints on the stride-8 map
  prev_action: true       # not in the paper: previous-action embedding on each token
train:
  lr: 0.002
  batch_size: 32
  warmup_steps: 200
  tracking_weight: 20.0   # each term's gradient matters: tracking MSE is in normalised coordinates
  distance_weight: 0.001  # the distance MSE is in steps^2 (about 100 at init)
  augment: 0.2
  cache_frames: true
  val_interval: 500
  val_episodes: 150
  checkpoint_interval: 250
gen:
  camera_height_range_m: [0.4, 1.3]
  camera_hfov_range_deg: [60.0, 100.0]
