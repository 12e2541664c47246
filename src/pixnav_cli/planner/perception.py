"""Stages 1 and 2: perceive each view (VLM captions or simulator ground truth) and summarize into records.

Perceivers sit behind `Perceiver` and a registry keyed by `planner.perception` (`vlm` | `sim` | `learned`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Protocol

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.errors import InputError
from pixnav_cli.planner.client import fit_image, user_message
from pixnav_cli.planner.priors import ROOM_TYPES, UNKNOWN_ROOM, room_prior
from pixnav_cli.planner.schemas import summary_schema
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Caption, Panorama, Summary, View, ViewRecord


class Perceiver(Protocol):
    def caption(self, view_id: int, view: View) -> Caption: ...


PERCEIVERS: dict[str, Callable[[PlannerConfig, LLMSession], Perceiver]] = {}


def register_perceiver(name: str):
    def deco(factory):
        PERCEIVERS[name] = factory
        return factory

    return deco


@register_perceiver("vlm")
class VlmPerceiver:
    """The paper's two queries per view: the room type, and the objects with details."""

    def __init__(self, cfg: PlannerConfig, session: LLMSession):
        self.cfg, self.session = cfg, session

    def caption(self, view_id: int, view: View) -> Caption:
        room_tpl = self.session.prompts.get("perceive_room")
        obj_tpl = self.session.prompts.get("perceive_objects")
        room_q = room_tpl.render(room_types=", ".join(ROOM_TYPES))
        obj_q = obj_tpl.render(max_objects=self.cfg.max_objects)
        image, _ = fit_image(view.rgb, self.cfg.vlm_max_side_px)
        room = self.session.ask_text("vlm", "perceive", room_tpl.ref, [user_message(room_q, [image])])
        objects = self.session.ask_text("vlm", "perceive", obj_tpl.ref, [user_message(obj_q, [image])])
        return Caption(view_id=view_id, angle_deg=view.angle_deg, room=room, objects=objects, source="vlm")


def _where(view: View, instance_id: int) -> str:
    """'left, near' style position of an instance from its mask (and depth, when known)."""
    import numpy as np

    ys, xs = np.nonzero(view.instance == instance_id)
    width = view.rgb.shape[1]
    cx = xs.mean() / max(width - 1, 1)
    side = "left" if cx < 1 / 3 else "right" if cx > 2 / 3 else "centre"
    if view.depth is None:
        return side
    dist = float(np.median(view.depth[ys, xs]))
    return f"{side}, {dist:.1f} m away"


@register_perceiver("sim")
class SimPerceiver:
    """Ground-truth room and object labels of a simulated view, written out as captions (no model needed)."""

    def __init__(self, cfg: PlannerConfig, session: LLMSession):
        self.cfg = cfg

    def caption(self, view_id: int, view: View) -> Caption:
        if view.truth is None:
            raise InputError(
                "sim perception needs a panorama captured in the simulator (--sim-seed N): for camera images "
                "use --perception vlm"
            )
        name = view.truth.room_type.replace("_", " ")
        room = f"This is {'an' if name[0] in 'aeiou' else 'a'} {name}."
        ranked = sorted(view.truth.objects, key=lambda i: -view.truth.pixels.get(i, 0))[: self.cfg.max_objects]
        lines = [f"{view.truth.objects[i].replace('_', ' ')} ({_where(view, i)})" for i in ranked]
        return Caption(
            view_id=view_id, angle_deg=view.angle_deg, room=room, objects="\n".join(lines) or "nothing but walls and floor", source="sim"
        )


def infer_room(objects: list[str]) -> str:
    """The room type that best explains the objects in view, by the commonsense table the `prior` planner
    uses (the product of P(object | room)); 'unknown' when nothing is in view."""
    if not objects:
        return UNKNOWN_ROOM
    return max(ROOM_TYPES, key=lambda r: sum(math.log(room_prior(o, r)) for o in objects))


@register_perceiver("learned")
class LearnedPerceiver:
    """What the shipped segmenter (`planner.segmenter`) labels in each view: the categories covering at least
    `planner.learned_min_pixels`, and the room type they point to (`infer_room`). No server, RGB only."""

    def __init__(self, cfg: PlannerConfig, session: LLMSession):
        from pixnav_cli.segmentation.model import load_segmenter

        self.cfg, self.segmenter = cfg, load_segmenter(cfg.segmenter)

    def caption(self, view_id: int, view: View) -> Caption:
        import numpy as np

        from pixnav_cli.sim.semantics import CATEGORIES

        label = self.segmenter.labels(view.rgb)
        need = learned_min_pixels(self.cfg, label.shape)
        counts = np.bincount(label.ravel(), minlength=len(CATEGORIES) + 2)
        seen = sorted((i for i in range(1, len(CATEGORIES) + 1) if counts[i] >= need), key=lambda i: -counts[i])
        objects = [CATEGORIES[i - 1] for i in seen][: self.cfg.max_objects]
        room = infer_room(objects)
        lines = [f"{o.replace('_', ' ')} ({counts[i]} px)" for o, i in zip(objects, seen, strict=False)]
        return Caption(view_id=view_id, angle_deg=view.angle_deg, room=f"By its objects, a {room.replace('_', ' ')}.",
                       objects="\n".join(lines) or "nothing but walls and floor", source="learned",
                       record=ViewRecord(id=view_id, angle_deg=view.angle_deg, room_type=room, objects=sorted(set(objects))))


def learned_min_pixels(cfg: PlannerConfig, shape: tuple[int, ...]) -> int:
    """`planner.learned_min_pixels` (given at 160x120) for an image of `shape`."""
    return max(1, round(cfg.learned_min_pixels * shape[0] * shape[1] / (160 * 120)))


def resolve_perception(cfg: PlannerConfig, source: str) -> str:
    """The perceiver used for a panorama from `source` ('auto' becomes sim for simulator panoramas, else vlm)."""
    if cfg.perception != "auto":
        return cfg.perception
    return "sim" if source == "sim" else "vlm"


def perceive(panorama: Panorama, cfg: PlannerConfig, session: LLMSession) -> list[Caption]:
    """Stage 1: one caption per view."""
    kind = resolve_perception(cfg, panorama.source)
    if kind != "vlm" or cfg.parallel_requests == 1 or len(panorama.views) == 1:
        perceiver = PERCEIVERS[kind](cfg, session)
        return [perceiver.caption(i, view) for i, view in enumerate(panorama.views)]
    from concurrent.futures import ThreadPoolExecutor

    forks = [session.fork() for _ in panorama.views]
    with ThreadPoolExecutor(max_workers=cfg.parallel_requests) as pool:
        futures = [pool.submit(PERCEIVERS[kind](cfg, fork).caption, i, view) for i, (fork, view) in enumerate(zip(forks, panorama.views, strict=True))]
        captions = [f.result() for f in futures]
    for fork in forks:  # the exchange log stays in view order, as if run one by one
        session.exchanges += fork.exchanges
    return captions


def _format_captions(captions: list[Caption]) -> str:
    blocks = []
    for c in captions:
        blocks.append(f"View {c.view_id} (angle {c.angle_deg:g} deg):\nRoom: {c.room}\nObjects:\n{c.objects}")
    return "\n\n".join(blocks)


def summarize(captions: list[Caption], panorama: Panorama, cfg: PlannerConfig, session: LLMSession) -> Summary:
    """Stage 2: JSON records {id, angle_deg, room_type, objects}.

    Ground-truth captions are summarized exactly from the labels; VLM captions by the LLM (validated,
    and repaired on a malformed reply).
    """
    if captions and all(c.record is not None for c in captions):  # learned perception knows its records
        return Summary(views=[c.record for c in captions])
    if captions and all(c.source == "sim" for c in captions):
        return Summary(
            views=[
                ViewRecord(
                    id=c.view_id,
                    angle_deg=c.angle_deg,
                    room_type=panorama.views[c.view_id].truth.room_type,
                    objects=sorted(set(panorama.views[c.view_id].truth.objects.values())),
                )
                for c in captions
            ]
        )
    tpl = session.prompts.get("summarize")
    ids = [c.view_id for c in captions]
    request_schema = summary_schema(Summary, ids)
    prompt = tpl.render(captions=_format_captions(captions), schema=json.dumps(request_schema, separators=(",", ":")))

    def check(s: Summary) -> None:
        got = [v.id for v in s.views]
        if sorted(got) != sorted(ids):
            raise ValueError(f"views must have exactly the ids {ids}, one record each; got {got}")

    summary = session.ask_json("llm", "summarize", tpl.ref, [user_message(prompt)], Summary, check, request_schema)
    angles = {c.view_id: c.angle_deg for c in captions}
    views = sorted((v.model_copy(update={"angle_deg": angles[v.id]}) for v in summary.views), key=lambda v: v.id)
    return Summary(views=views)
