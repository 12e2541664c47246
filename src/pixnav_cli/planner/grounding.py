"""Stage 5: turn the decision into a pixel goal.

The target in sight: the centre of its mask (or box). Not in sight: the centre of the floor region of the
chosen view (the paper found this works best). Backends behind `Grounder`, chosen by `planner.grounding.type`:
- `sim`: ground-truth instance masks; floor from depth + labels (structure pixels at floor height).
- `vlm`: the VLM returns a box as JSON (prompt `ground`); the floor is asked for as a box too.
- `http`: an external detection/segmentation service (contract in docs/planner.md).
- `learned`: the shipped segmenter's masks (`segmentation.model`), target class and floor class; RGB only.
Where a view carries a floor mask (simulator, or any RGB-D view) every backend uses it for the floor; for a
plain image whose floor cannot be found the pixel falls back to the bottom-centre heuristic
(x = W/2, y = 0.8 H), and says so in `PixelGoal.source`.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable
from typing import Any, Protocol

from pydantic import BaseModel, Field

from pixnav_cli.config.planner import (
    HttpGroundingConfig,
    LearnedGroundingConfig,
    PlannerConfig,
    SimGroundingConfig,
    VlmGroundingConfig,
)
from pixnav_cli.errors import InputError, LLMError
from pixnav_cli.planner.client import fit_image, png_data_url, user_message
from pixnav_cli.planner.perception import learned_min_pixels, resolve_perception
from pixnav_cli.planner.priors import canonical_object
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Decision, GoalSource, Panorama, PixelDecision, PixelGoal, View

FLOOR_HEURISTIC = (0.5, 0.8)  # (x, y) as fractions of (W, H)


class Hit(BaseModel):
    pixel: tuple[int, int]
    source: GoalSource
    box: list[float] | None = None
    mask_pixels: int | None = None


class Grounder(Protocol):
    name: str

    def locate(self, view: View, query: str) -> Hit | None: ...

    def floor(self, view: View) -> Hit | None: ...


GROUNDERS: dict[str, Callable[[Any, PlannerConfig, LLMSession], Grounder]] = {}


def register_grounder(name: str):
    def deco(factory):
        GROUNDERS[name] = factory
        return factory

    return deco


def mask_centre(mask: Any) -> tuple[tuple[int, int], int] | None:
    """Centre of the largest connected region of a boolean mask: the region's pixel nearest its centroid.

    Returns ((x, y), region size in pixels), or None for an empty mask. The pixel is always on the mask,
    even for a ring- or L-shaped region.
    """
    import cv2
    import numpy as np

    m = np.asarray(mask, dtype=np.uint8)
    if not m.any():
        return None
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(m, connectivity=8)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    ys, xs = np.nonzero(labels == best)
    cx, cy = centroids[best]
    k = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
    return (int(xs[k]), int(ys[k])), int(stats[best, cv2.CC_STAT_AREA])


def box_centre(box: list[float], width: int, height: int) -> tuple[int, int]:
    x0, y0, x1, y1 = box
    x = min(max(round((x0 + x1) / 2), 0), width - 1)
    y = min(max(round((y0 + y1) / 2), 0), height - 1)
    return int(x), int(y)


def floor_from_mask(view: View) -> Hit | None:
    if view.floor is None:
        return None
    found = mask_centre(view.floor)
    if found is None:
        return None
    return Hit(pixel=found[0], source="floor_mask", mask_pixels=found[1])


def floor_heuristic(view: View) -> Hit:
    width, height = view.size
    return Hit(pixel=(int(FLOOR_HEURISTIC[0] * (width - 1)), int(FLOOR_HEURISTIC[1] * (height - 1))), source="floor_heuristic")


@register_grounder("sim")
class SimGrounder:
    name = "sim"

    def __init__(self, gcfg: SimGroundingConfig, cfg: PlannerConfig, session: LLMSession):
        self.min_pixels = gcfg.min_pixels

    def locate(self, view: View, query: str) -> Hit | None:
        import numpy as np

        if view.instance is None or view.truth is None:
            raise InputError("sim grounding needs a panorama captured in the simulator (--sim-seed N): use --grounding vlm or http")
        want = canonical_object(query)
        ids = [i for i, cat in view.truth.objects.items() if canonical_object(cat) == want]
        if not ids:
            return None
        mask = np.isin(view.instance, ids)
        found = mask_centre(mask)
        if found is None or found[1] < self.min_pixels:
            return None
        ys, xs = np.nonzero(mask)
        box = [float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())]
        return Hit(pixel=found[0], source="mask", box=box, mask_pixels=found[1])

    def floor(self, view: View) -> Hit | None:
        return floor_from_mask(view)


@register_grounder("learned")
class LearnedGrounder:
    """The learned segmenter's masks: the target's largest region, and the floor class for the floor. RGB
    only, so it works on camera images as on simulator views."""

    name = "learned"

    def __init__(self, gcfg: Any, cfg: PlannerConfig, session: LLMSession):
        from pixnav_cli.segmentation.model import load_segmenter

        self.cfg, self.segmenter = cfg, load_segmenter(cfg.segmenter)

    def _hit(self, view: View, class_id: int, source: GoalSource, min_pixels: int) -> Hit | None:
        import numpy as np

        mask = self.segmenter.labels(view.rgb) == class_id
        found = mask_centre(mask)
        if found is None or found[1] < min_pixels:
            return None
        ys, xs = np.nonzero(mask)
        return Hit(pixel=found[0], source=source, box=[float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())],
                   mask_pixels=found[1])

    def locate(self, view: View, query: str) -> Hit | None:
        from pixnav_cli.sim.semantics import CATEGORIES, category_id

        want = canonical_object(query)
        if want not in CATEGORIES:
            return None
        return self._hit(view, category_id(want), "mask", learned_min_pixels(self.cfg, view.rgb.shape))

    def floor(self, view: View) -> Hit | None:
        from pixnav_cli.segmentation.frames import FLOOR_CLASS

        return self._hit(view, FLOOR_CLASS, "floor_mask", 1)


class BoxReply(BaseModel):
    found: bool = Field(description="true if the thing is visible")
    box: list[float] | None = Field(None, description="[x_min, y_min, x_max, y_max] in pixels, or null")


def check_box(reply: BoxReply) -> None:
    if not reply.found:
        return
    if reply.box is None or len(reply.box) != 4:
        raise ValueError("when found is true, box must be four numbers [x_min, y_min, x_max, y_max]")
    x0, y0, x1, y1 = reply.box
    if x1 < x0 or y1 < y0:
        raise ValueError(f"box {reply.box} has x_max < x_min or y_max < y_min")


@register_grounder("vlm")
class VlmGrounder:
    """Asks the VLM for a box. Coordinates all <= 1 are read as fractions of the image size, else as pixels."""

    name = "vlm"

    def __init__(self, gcfg: Any, cfg: PlannerConfig, session: LLMSession):
        self.session = session
        self.max_side = cfg.vlm_max_side_px

    def _ask(self, view: View, query: str) -> list[float] | None:
        """The box in the view's own pixels (the VLM sees a copy shrunk to planner.vlm_max_side_px)."""
        tpl = self.session.prompts.get("ground")
        image, scale = fit_image(view.rgb, self.max_side)
        height, width = image.shape[:2]
        schema = json.dumps(BoxReply.model_json_schema(), separators=(",", ":"))
        prompt = tpl.render(query=query.replace("_", " "), width=width, height=height, schema=schema)
        reply = self.session.ask_json("vlm", "ground", tpl.ref, [user_message(prompt, [image])], BoxReply, check_box)
        if not reply.found or reply.box is None:
            return None
        box = list(reply.box)
        if max(box) <= 1.0:
            box = [box[0] * (width - 1), box[1] * (height - 1), box[2] * (width - 1), box[3] * (height - 1)]
        return [c / scale for c in box]

    def locate(self, view: View, query: str) -> Hit | None:
        box = self._ask(view, query)
        if box is None:
            return None
        return Hit(pixel=box_centre(box, *view.size), source="box", box=box)

    def floor(self, view: View) -> Hit | None:
        hit = floor_from_mask(view)
        if hit is not None:
            return hit
        box = self._ask(view, "visible floor area")
        if box is None:
            return None
        return Hit(pixel=box_centre(box, *view.size), source="floor_box", box=box)


class Detection(BaseModel):
    label: str = ""
    score: float = 1.0
    box: list[float] | None = None
    mask: str | None = Field(None, description="base64 PNG, single channel, non-zero = object, same size as the image")


class DetectReply(BaseModel):
    detections: list[Detection]


def decode_mask(data: str, width: int, height: int) -> Any:
    import cv2
    import numpy as np

    if data.startswith("data:"):
        data = data.split(",", 1)[1]
    buf = np.frombuffer(base64.b64decode(data), dtype=np.uint8)
    mask = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    if mask is None or mask.shape != (height, width):
        got = None if mask is None else mask.shape
        raise LLMError(f"the grounding service sent a mask of shape {got}, expected ({height}, {width}): fix the service")
    return mask > 0


@register_grounder("http")
class HttpGrounder:
    """POST {image, query, width, height} to `planner.grounding.url`; read {detections: [...]} back."""

    name = "http"

    def __init__(self, gcfg: HttpGroundingConfig, cfg: PlannerConfig, session: LLMSession):
        if not gcfg.url:
            raise LLMError("http grounding needs a service URL: --set 'planner.grounding={type: http, url: http://HOST:PORT/detect}'")
        self.cfg = gcfg

    def _detect(self, view: View, query: str) -> Detection | None:
        import httpx

        width, height = view.size
        body = {"image": png_data_url(view.rgb), "query": query.replace("_", " "), "width": width, "height": height}
        try:
            resp = httpx.post(self.cfg.url, json=body, timeout=self.cfg.timeout_s)
        except httpx.ConnectError:
            raise LLMError(f"cannot connect to the grounding service at {self.cfg.url}: start it or fix planner.grounding.url") from None
        except httpx.TimeoutException:
            raise LLMError(f"the grounding service at {self.cfg.url} did not answer in {self.cfg.timeout_s:g} s: raise planner.grounding.timeout_s") from None
        if resp.status_code != 200:
            raise LLMError(f"the grounding service at {self.cfg.url} answered HTTP {resp.status_code}: {resp.text[:160]!r}")
        try:
            reply = DetectReply.model_validate(resp.json())
        except ValueError as exc:
            raise LLMError(f"the grounding service sent no valid {{detections: [...]}} reply ({str(exc)[:120]}): see docs/planner.md") from None
        good = [d for d in reply.detections if d.score >= self.cfg.min_score and (d.box is not None or d.mask)]
        return max(good, key=lambda d: d.score) if good else None

    def _hit(self, view: View, det: Detection, floor: bool) -> Hit:
        if det.mask:
            found = mask_centre(decode_mask(det.mask, *view.size))
            if found is not None:
                return Hit(pixel=found[0], source="floor_mask" if floor else "mask", box=det.box, mask_pixels=found[1])
        return Hit(pixel=box_centre(det.box, *view.size), source="floor_box" if floor else "box", box=det.box)

    def locate(self, view: View, query: str) -> Hit | None:
        det = self._detect(view, query)
        return None if det is None else self._hit(view, det, floor=False)

    def floor(self, view: View) -> Hit | None:
        hit = floor_from_mask(view)
        if hit is not None:
            return hit
        det = self._detect(view, "floor")
        return None if det is None else self._hit(view, det, floor=True)


def resolve_grounding(cfg: PlannerConfig, source: str) -> Any:
    """The grounding config used for a panorama from `source`: 'auto' becomes learned with learned perception
    (no oracle anywhere), else sim for simulator panoramas and vlm for images."""
    if cfg.grounding.type != "auto":
        return cfg.grounding
    if resolve_perception(cfg, source) == "learned":
        return LearnedGroundingConfig()
    return SimGroundingConfig() if source == "sim" else VlmGroundingConfig()


def ground(decision: Decision, panorama: Panorama, cfg: PlannerConfig, session: LLMSession) -> PixelGoal:
    """Stage 5: the target's mask centre when in sight, else the centre of the chosen view's floor (or the
    pixel a `PixelDecision` placed)."""
    gcfg = resolve_grounding(cfg, panorama.source)
    grounder = GROUNDERS[gcfg.type](gcfg, cfg, session)
    if not 0 <= decision.view_id < len(panorama.views):
        raise LLMError(f"the plan chose view {decision.view_id} but the panorama has {len(panorama.views)} views")
    view = panorama.views[decision.view_id]
    hit, query = None, "floor"
    if isinstance(decision, PixelDecision) and not decision.target_in_sight:  # the planner placed it (frontier)
        hit = Hit(pixel=decision.pixel, source="frontier")
    if decision.target_in_sight:
        hit = grounder.locate(view, decision.goal)
        query = decision.goal if hit is not None else "floor"
    if hit is None:
        hit = grounder.floor(view) or floor_heuristic(view)
    return PixelGoal(
        view_id=decision.view_id,
        angle_deg=view.angle_deg,
        pixel=hit.pixel,
        query=query,
        source=hit.source,
        box=hit.box,
        mask_pixels=hit.mask_pixels,
        backend=grounder.name,
    )
