"""`PolicyRunner`: step-by-step PixNav inference with cached encodings; `CheckpointPolicy`: a checkpoint
behind the one policy interface (`policy.interface`), run by a PolicyRunner.

The public PixNav code re-encodes the whole history through ResNet-18 at every step. Here each frame is
encoded once; the decoder keeps its self-attention keys/values per layer (a KV cache), so a step costs one
ResNet forward plus one decoder token whatever the step index. Outputs equal a full-sequence forward
(`tests/policy/test_runner.py`).

Episode protocol (as in the public code): `reset(first_rgb, goal_pixel)` encodes the goal (first frame +
goal mask); the first `step` receives that same first frame, then one `step` per new observation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import ClassVar

import numpy as np

from pixnav_cli import odometry
from pixnav_cli.actions import NUM_ACTIONS, START_ACTION, Action
from pixnav_cli.config import PixnavConfig
from pixnav_cli.config.policy import RUN_OPTIONS, RunnerOptions
from pixnav_cli.config.sim import CameraConfig
from pixnav_cli.errors import ConfigError, InputError
from pixnav_cli.policy.checkpoint import checkpoint_hash, load_checkpoint, resolve_checkpoint
from pixnav_cli.policy.interface import EpisodeRules, EpisodeStart, Oracle, PolicyDecision

#: Stop modules (model.runner.stop_module) loaded in this process, by resolved path
_JUDGES: dict = {}


@dataclass
class RunnerOutput:
    action: int  # pixnav_cli.actions.Action id
    track: tuple[float, float] | None  # goal pixel (x, y) in this frame, image convention; None without a tracking head
    distance: float | None  # predicted steps remaining to Stop; None without a distance head
    probs: np.ndarray  # (6,) action probabilities after masking (what `action` was chosen from)
    choice: int | None = None  # the model's own choice (argmax, then options.stop_ahead_steps), before the step budget


class PolicyRunner:
    def __init__(self, model, cfg: PixnavConfig, device: str = "cpu", options: RunnerOptions | None = None):
        import torch

        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.cfg = cfg
        self.options = options or cfg.model.runner
        self.max_steps = model.cfg.max_steps
        self.meta: dict = {}  # checkpoint meta (step, metrics, path) when built by `load`
        self.t = 0
        self._goal = None
        self.camera: CameraConfig | None = None  # the camera in use, when it is not the checkpoint's (a robot's)

    @classmethod
    def load(cls, ckpt_path: str | Path, device: str = "cpu", options: RunnerOptions | None = None) -> PolicyRunner:
        model, cfg, meta = load_checkpoint(ckpt_path, device=device)
        runner = cls(model, cfg, device=device, options=options)
        runner.meta = meta
        return runner

    def _frame(self, rgb: np.ndarray):
        import torch

        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise InputError(f"frames must be (H, W, 3) uint8 arrays, got {rgb.shape} {rgb.dtype}: convert with np.asarray(img, np.uint8)")
        if self._goal is not None and rgb.shape[:2] != self._hw:
            raise InputError(f"frame is {rgb.shape[1]}x{rgb.shape[0]} but the episode started at {self._hw[1]}x{self._hw[0]}: keep one camera resolution per episode")
        return torch.from_numpy(np.ascontiguousarray(rgb)).to(self.device)[None]  # (1, H, W, 3)

    @property
    def uses_depth(self) -> bool:
        """Whether the model takes depth frames (model.depth_input, with no options.depth_estimator to give them from
        the RGB frame): then `reset` and `step` need them."""
        return bool(self.model.cfg.depth_input) and not self.options.depth_estimator

    def _estimator(self):
        """The depth estimator of options.depth_estimator, loaded once per process (None without one)."""
        if not self.options.depth_estimator:
            return None
        from pixnav_cli.policy.monodepth import load_estimated_depth

        return load_estimated_depth(self.options.depth_estimator)

    def _depth(self, depth: np.ndarray | None, frame=None):
        """(H, W) z-depth in metres -> (1, H, W) f32 tensor for a model with model.depth_input (else None); with
        options.depth_estimator, the estimate from `frame` (1, H, W, 3) instead, at the model's input size."""
        import torch

        if not self.model.cfg.depth_input:
            return None
        if self.options.depth_estimator:
            return self._estimator().planes(frame, self._camera_hf).to(self.device)
        if depth is None:
            raise InputError("this checkpoint takes depth frames (model.depth_input): pass depth=(H, W) metres with each "
                             "frame, or use an RGB checkpoint")
        depth = np.asarray(depth, np.float32)
        if depth.shape != self._hw:
            raise InputError(f"depth is {depth.shape[::-1]} but the frames are {self._hw[::-1]}: give one depth value per pixel")
        return torch.from_numpy(np.ascontiguousarray(depth)).to(self.device)[None]

    def reset(self, first_rgb: np.ndarray, goal_pixel: tuple[float, float], camera: CameraConfig | None = None,
              first_depth: np.ndarray | None = None) -> None:
        """Start an episode: the goal is `goal_pixel` (x, y) in `first_rgb`, seen by `camera` (default: the
        checkpoint's; its height and FOV place the goal for models with model.dead_reckoning). `first_depth`
        (H, W) metres: the first frame's depth, for a model with model.depth_input."""
        import torch

        self.check_options()
        self._goal = None
        frame = self._frame(first_rgb)
        self._hw = tuple(frame.shape[1:3])
        cam, acts = camera or self.camera or self.cfg.camera, self.cfg.actions
        self._camera_hf = (cam.height_m, cam.hfov_deg)  # what a depth estimator is told about the camera
        with torch.inference_mode():
            gp = torch.tensor([goal_pixel], dtype=torch.float32, device=self.device)
            self._planes = self.model.goal_planes(frame, gp, self._depth(first_depth, frame))  # (1, goal_channels, h, w)
            self._goal = self.model.encode_goal(self._planes)  # (1, d_goal)
            self._memory = self.model.fusion.memory(self._goal)  # (1, 1, d_model)
        self._caches = [{} for _ in self.model.blocks]
        self._last: RunnerOutput | None = None
        self._prev = START_ACTION  # the previous action, for models with model.prev_action
        self._ahead_left: int | None = None  # steps left of the approach after a Stop (options.stop_ahead_steps)
        goal, guessed = odometry.goal_guess(goal_pixel, self._hw[1], self._hw[0], cam.height_m, cam.hfov_deg)
        self.reckoner = odometry.DeadReckoner(goal, guessed, acts.forward_m, acts.turn_deg)  # model.dead_reckoning's input
        if self.options.walk_from_depth:  # not in the paper: the walk and the reckoning gates use measured depth
            if self.options.depth_estimator:  # estimated from the first frame, at its own size
                first_depth = self._estimator().full(frame, self._camera_hf)
            goal, guessed = odometry.goal_from_depth(goal_pixel, np.asarray(first_depth, np.float32), cam.hfov_deg), False
        self.walker = odometry.GuessWalker(goal, guessed, acts.forward_m, acts.turn_deg,  # options.handover_after
                                           bump_stop=self.options.walk_bump_stop)
        self._still = 0  # actions in a row that moved the robot nowhere
        self.handed_over_at: int | None = None  # the step (1-based) the goal-guess walk took over (options.handover_after)
        self.events: list[str] = []  # what the options not in the paper did this episode, in order (report notes)
        near = self.options.walk_within_m
        if near is not None and not self.walker.reckoner.guessed and self.walker.range0 < near:  # not in the paper
            self.handed_over_at = 1
            self.events.append(f"the goal-guess walk takes the episode: its goal is {self.walker.range0:.1f} m away "
                               "(model.runner.walk_within_m)")
        self.judge = self._judge()
        if self.judge is not None:
            self.judge.reset(np.asarray(first_rgb), goal_pixel)
        self.t = 0

    def check_options(self) -> None:
        """Raise ConfigError for runner options this model cannot honour."""
        if self.options.walk_from_depth and not self.model.cfg.depth_input:
            raise ConfigError("model.runner.walk_from_depth needs a checkpoint with model.depth_input (it has no depth to "
                              "walk by): drop the option, or use --policy heuristic-depth")
        if self.options.depth_estimator and not self.model.cfg.depth_input:
            raise ConfigError("model.runner.depth_estimator needs a checkpoint with model.depth_input (an RGB checkpoint has "
                              "no depth plane to fill): drop the option, or use a model trained with model.depth_input")
        self._estimator()  # a missing or damaged file is refused before the first episode

    def step(self, rgb: np.ndarray, action_mask: np.ndarray | None = None, collided: bool = False,
             depth: np.ndarray | None = None) -> RunnerOutput:
        """One observation -> one action. `action_mask[a]` False forbids action a; `collided` is whether the
        previous action collided (forbids MoveAhead when `options.forbid_ahead_after_collision`); `depth` (H, W)
        metres: the frame's depth, for a model with model.depth_input."""
        if self._goal is None:
            raise InputError("PolicyRunner.step before reset: call runner.reset(first_rgb, goal_pixel) first")
        if self.t >= self.max_steps:  # the history is full: the episode is over
            last = self._last
            return RunnerOutput(int(Action.STOP), last.track, last.distance, last.probs, int(Action.STOP))
        if self.t > 0:  # the action executed before this step, as odometry knows it
            self.walker.observe(self._prev, collided)
            self.reckoner.integrate(self._prev, collided)
            self._still = 0 if self._prev == Action.MOVE_AHEAD and not collided else self._still + 1
        frame = self._frame(rgb)
        out = self._forward(frame, self._depth(depth, frame))
        self.t += 1
        allowed = np.ones(NUM_ACTIONS, dtype=bool) if action_mask is None else np.asarray(action_mask, dtype=bool).copy()
        if allowed.shape != (NUM_ACTIONS,):
            raise InputError(f"action_mask must have shape ({NUM_ACTIONS},), got {allowed.shape}")
        if collided and self.options.forbid_ahead_after_collision:
            allowed[Action.MOVE_AHEAD] = False
        gate = self.options.stop_max_distance
        if gate is not None and out["distance"] is not None and out["distance"] > gate:  # not in the paper: no Stop while the goal looks far
            allowed[Action.STOP] = False
        reach = self.options.stop_max_range_m
        if reach is not None and out["range_m"] is not None and out["range_m"] > reach:  # not in the paper (metric head)
            allowed[Action.STOP] = False
        if self._far_by_reckoning(self.options.stop_reckoned_fraction):  # not in the paper: no Stop before most of
            allowed[Action.STOP] = False  # the guessed range is walked
        if not allowed.any():
            raise InputError("action_mask forbids every action: allow at least Stop")
        probs = _masked_softmax(out["logits"], allowed)
        choice = int(np.argmax(probs))
        self._hand_over_early_stop(choice)
        choice = self._handover(choice if self.handed_over_at is not None else self._approach(choice, allowed), allowed)
        if self._veto_stop(choice, allowed, rgb):
            self._ahead_left = None  # the approach, if one was under way, is over: the model decides again
            allowed[Action.STOP] = False
            probs = _masked_softmax(out["logits"], allowed)
            choice = int(np.argmax(probs))
        action = int(Action.STOP) if self.t >= min(self.options.step_budget, self.max_steps) else choice
        self._last = RunnerOutput(action, out["track"], out["distance"], probs, choice)
        self._prev = action
        return self._last

    def _judge(self):
        """The Stop module of options.stop_module, loaded once per process (None without one)."""
        if not self.options.stop_module:
            return None
        from pixnav_cli.policy.stopper import StopJudge

        path = Path(self.options.stop_module).expanduser().resolve()
        if path not in _JUDGES:
            _JUDGES[path] = StopJudge(path)
        return _JUDGES[path]

    def _veto_stop(self, action: int, allowed: np.ndarray, rgb: np.ndarray) -> bool:
        """Not in the paper (`stop_module`): a Stop of the model's (at once, or at the end of its approach,
        `stop_ahead_steps`) is masked while the Stop module says the goal is not within reach here; the walk's
        Stops after a handover are its own."""
        if self.judge is None or action != Action.STOP or self.handed_over_at is not None:
            return False
        if allowed.sum() < 2:  # Stop is all the action mask allows
            return False
        p = self.judge.p_arrived(np.asarray(rgb), self.reckoner.features())
        min_p = 0.5 if self.options.stop_module_min_p is None else self.options.stop_module_min_p
        kept = p >= min_p
        self.events.append(f"Stop {'kept' if kept else 'vetoed'} by the Stop module at step {self.t} (p = {p:.2f})")
        return not kept

    def _approach(self, action: int, allowed: np.ndarray) -> int:
        """Not in the paper: after the model's first Stop, MoveAhead up to `stop_ahead_steps` times, then Stop."""
        if self._ahead_left is None:
            if action != Action.STOP or not self.options.stop_ahead_steps:
                return action
            self._ahead_left = self.options.stop_ahead_steps
        if self._ahead_left == 0 or not allowed[Action.MOVE_AHEAD]:  # done, or a bump ends the approach
            return int(Action.STOP)
        self._ahead_left -= 1
        return int(Action.MOVE_AHEAD)

    def _handover(self, action: int, allowed: np.ndarray) -> int:
        """Not in the paper (`handover_after`): once the model has moved nowhere for that many actions, the
        heuristic's walk to the goal guess decides for the rest of the episode (within the action mask)."""
        n = self.options.handover_after
        if self.handed_over_at is None and n and self._ahead_left is None and self._still >= n:
            self.handed_over_at = self.t
            self.events.append(f"handed over to the goal-guess walk at step {self.t} (model.runner.handover_after)")
        if self.handed_over_at is None:
            return action
        walk = int(self.walker.decide())
        return walk if allowed[walk] else action

    def _hand_over_early_stop(self, action: int) -> None:
        """Not in the paper (`stop_handover_fraction`): the model's first Stop, made while the dead-reckoned goal
        guess is still far, hands the episode to the goal-guess walk instead of stopping."""
        if (action != Action.STOP or self.handed_over_at is not None or self._ahead_left is not None
                or not self._far_by_reckoning(self.options.stop_handover_fraction)):
            return
        self.handed_over_at = self.t
        dist, _ = self.walker.reckoner.to_goal()
        self.events.append(f"Stop at step {self.t} handed over to the goal-guess walk, the guess {dist:.1f} m away "
                           "(model.runner.stop_handover_fraction)")

    def _far_by_reckoning(self, frac: float | None) -> bool:
        """Whether the dead-reckoned goal guess is farther than `frac` of its first range (a fixed-range guess:
        fewer than GUESSED_ARRIVE_WALK_M walked toward it); False for `frac` None."""
        if frac is None:
            return False
        dist, _ = self.walker.reckoner.to_goal()  # the walk's goal: the floor-plane guess, or measured (walk_from_depth)
        if self.walker.reckoner.guessed:
            return self.walker.range0 - dist < odometry.GUESSED_ARRIVE_WALK_M
        return dist > frac * self.walker.range0

    def executed(self, action: int) -> None:
        """Tell the runner which action was actually executed after the last `step`, when it was not the
        runner's own choice (DAgger's mixed rollouts, a safety override); models with model.prev_action see it."""
        self._prev = int(action)

    def _forward(self, frame, depth=None) -> dict:
        import torch

        m = self.model
        with torch.inference_mode():
            obs = m.encode_frames(frame, self._planes, depth=depth)[:, None]  # (1, 1, d_obs)
            prev = torch.tensor([[self._prev]], device=self.device)  # (1, 1)
            odo = torch.from_numpy(self.reckoner.features()).to(self.device)[None, None]  # (1, 1, F)
            h = m.decode(m.fusion(obs, self._goal, t0=self.t, prev=prev, odo=odo), self._memory, self._caches)  # (1, 1, C)
            heads = m.heads(h)
        H, W = self._hw
        track = None
        if "track" in heads:
            u, v = heads["track"][0, -1].float().cpu().numpy()
            track = (float(u) * (W - 1), float(v) * (H - 1))
        distance = float(heads["distance"][0, -1]) if "distance" in heads else None
        range_m = float(heads["goal_range"][0, -1]) if "goal_range" in heads else None
        return {"logits": heads["action_logits"][0, -1].float().cpu().numpy(), "track": track, "distance": distance,
                "range_m": range_m}


def _masked_softmax(logits: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    z = np.where(allowed, logits.astype(np.float64), -np.inf)
    e = np.exp(z - z.max())
    return (e / e.sum()).astype(np.float32)


class CheckpointPolicy:
    """A trained PixNav checkpoint (a path, run dir or name for `resolve_checkpoint`, e.g. `pretrained`).

    Under episode rules (an evaluation's protocol) the rules' collision rule goes to the runner and the
    episode loop, not the runner, applies step limits and forced stops (so `max_steps` means the same for
    every policy); each option not in the paper (config.policy.RUN_OPTIONS) is the checkpoint's unless this
    run's config sets it; torch runs one thread (one per worker: identical numbers for any --workers).
    Without rules (a robot) the checkpoint's own runner options hold, its step budget included."""

    privileged: ClassVar[bool] = False
    uses_frames: ClassVar[bool] = True

    def __init__(self, name_or_path: str, cfg: PixnavConfig, rules: EpisodeRules | None = None, device: str = "cpu") -> None:
        import torch

        if rules is not None:
            torch.set_num_threads(1)
        self.path = resolve_checkpoint(name_or_path)
        self.name = str(name_or_path)
        self.rules = rules
        self.runner = PolicyRunner.load(self.path, device=device)
        if rules is not None:
            mine, theirs = cfg.model.runner, self.runner.cfg.model.runner
            stops = {k: getattr(theirs if getattr(mine, k) is None else mine, k) for k in RUN_OPTIONS}
            self.runner.options = RunnerOptions(forbid_ahead_after_collision=rules.forbid_ahead_after_collision,
                                                step_budget=self.runner.max_steps, **stops)
        self.runner.check_options()  # before any episode starts
        self.camera = cfg.camera  # this run's camera (a sweep or a robot changes it), not the checkpoint's

    @property
    def uses_depth(self) -> bool:  # model.depth_input: `act` needs each frame's depth (`interface.uses_depth`)
        return self.runner.uses_depth

    @cached_property
    def sha256(self) -> str:
        return checkpoint_hash(self.path)

    def describe(self) -> dict:
        meta = {k: v for k, v in self.runner.meta.items() if k != "path"}
        return {"name": self.name, "kind": "checkpoint", "privileged": False, "path": str(self.path),
                "sha256": self.sha256, "model_max_steps": self.runner.max_steps,
                "runner_options": self.runner.options.model_dump(), "meta": meta,
                "config": self.runner.cfg.model_dump(mode="json")}

    def reset(self, start: EpisodeStart, oracle: Oracle | None) -> None:
        self.runner.reset(start.first_rgb, start.goal_pixel, camera=self.camera, first_depth=start.first_depth)
        self._noted = 0

    def act(self, rgb: np.ndarray | None, collided: bool, action_mask: np.ndarray | None = None,
            depth: np.ndarray | None = None) -> PolicyDecision:
        full = self.runner.t >= self.runner.max_steps  # the model's history is full: it can only Stop
        out = self.runner.step(rgb, action_mask=action_mask, collided=collided, depth=depth)
        if self.rules is None:  # a robot: the runner's own step budget
            action = out.action
        else:  # the runner's step budget is not the protocol's: take the model's choice (after masking)
            action = int(Action.STOP) if full else out.choice
        events = self.runner.events
        note = "; ".join(events) if len(events) > self._noted else None  # the episode's events so far, when one is new
        self._noted = len(events)
        return PolicyDecision(Action(action), out.track, out.distance, note=note)
