"""Typed inputs and outputs of the planner stages (perceive -> summarize -> cluster -> plan -> ground)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator


def normalize_name(text: str) -> str:
    """'Living Room' -> 'living_room', 'TV monitor' -> 'tv_monitor', 'Beds' stays 'beds'."""
    return "_".join(text.strip().lower().replace("-", " ").replace("_", " ").split())


#: a room type or object name, normalised on validation ("Living Room" -> "living_room")
Name = Annotated[str, AfterValidator(normalize_name)]


class ViewTruth(BaseModel):
    """Ground-truth labels of one simulated view (only panoramas captured in the simulator have them)."""

    room_type: str = Field(description="Type of the room most of the view's floor belongs to")
    objects: dict[int, str] = Field(description="Visible instance id -> category")
    pixels: dict[int, int] = Field(default_factory=dict, description="Visible pixels per instance id")


class View(BaseModel):
    """One panorama view: the image and, where known, depth, labels and ground truth."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    angle_deg: float = Field(description="Heading relative to the first view, degrees CCW")
    rgb: Any = Field(description="(H, W, 3) uint8 RGB")
    depth: Any | None = Field(None, description="(H, W) float32 z-depth, metres")
    semantic: Any | None = Field(None, description="(H, W) category ids (0 = structure)")
    instance: Any | None = Field(None, description="(H, W) object ids (0 = none)")
    floor: Any | None = Field(None, description="(H, W) bool floor mask, where known")
    truth: ViewTruth | None = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)"""
        return int(self.rgb.shape[1]), int(self.rgb.shape[0])

    @property
    def free_floor(self) -> float | None:
        """Fraction of the image that is walkable floor (the floor mask), None where no mask is known."""
        return None if self.floor is None else float(self.floor.mean())


class ViewCamera(BaseModel):
    """The camera a panorama's views were taken with, where known (what turns its depth into 3-D points)."""

    height_m: float = Field(description="Camera height above the floor, metres")
    hfov_deg: float = Field(description="Horizontal field of view, degrees")
    pitch_rad: float = Field(0.0, description="Camera pitch, radians (positive looks up)")
    near_m: float = Field(0.05, description="Depth below this is no measurement, metres")
    far_m: float = Field(20.0, description="Depth at (or near) this is no hit, metres")


class Panorama(BaseModel):
    """Views taken by turning in place (or images given with their angles)."""

    views: list[View]
    source: Literal["images", "sim"] = "images"
    pose: list[float] | None = Field(None, description="(x, y, yaw_rad) of the robot when captured in the simulator")
    camera: ViewCamera | None = Field(None, description="The camera, where known (the simulator's)")
    meta: dict[str, Any] = Field(default_factory=dict, description="Where the panorama came from (house, files)")


class ViewRecord(BaseModel):
    """Stage 2 output for one view."""

    id: int
    angle_deg: float
    room_type: Name
    objects: list[str]

    @field_validator("objects")
    @classmethod
    def _norm_objects(cls, v: list[str]) -> list[str]:
        return [normalize_name(o) for o in v if normalize_name(o)]


class Caption(BaseModel):
    """Stage 1 output for one view: the answers to the paper's two VLM queries."""

    view_id: int
    angle_deg: float
    room: str = Field(description="Answer to the room-type query")
    objects: str = Field(description="Answer to the objects-with-details query")
    source: Literal["vlm", "sim", "learned"] = "vlm"
    record: ViewRecord | None = Field(None, description="The view's record, where the perceiver knows it exactly "
                                      "(learned perception: what its segmenter labelled)")


class Summary(BaseModel):
    views: list[ViewRecord]


class RoomNode(BaseModel):
    id: str
    room_type: Name
    view_ids: list[int]


class RoomGraph(BaseModel):
    """Stage 3 output: the room the robot is in, room instances (groups of views) and their connections."""

    current_room: str = Field(description="id of the room the robot is in")
    rooms: list[RoomNode]
    edges: list[list[str]] = Field(default_factory=list, description="pairs of connected room ids")

    def room_of(self, view_id: int) -> RoomNode | None:
        return next((r for r in self.rooms if view_id in r.view_ids), None)


class ViewRoom(BaseModel):
    view_id: int
    room: str = Field(description="id of the room instance this view shows, e.g. r0")


class RoomAssignment(BaseModel):
    """Stage 3 reply (cluster.v2): each view's room instance, so every view is in exactly one room by construction."""

    views: list[ViewRoom] = Field(description="one entry per view, in view order")
    current_room: str = Field(description="id of the room the robot is in")
    edges: list[list[str]] = Field(default_factory=list, description="pairs of connected room ids")

    def to_graph(self, summary: Summary) -> RoomGraph:
        """Rooms in order of first appearance; a room's type is the most common type of its views."""
        types = {v.id: v.room_type for v in summary.views}
        members: dict[str, list[int]] = {}
        for v in self.views:
            members.setdefault(v.room, []).append(v.view_id)
        rooms = []
        for room, view_ids in members.items():
            kinds = [types.get(i, "unknown") for i in view_ids]
            rooms.append(RoomNode(id=room, room_type=max(kinds, key=lambda k: (kinds.count(k), -kinds.index(k))), view_ids=view_ids))
        return RoomGraph(current_room=self.current_room, rooms=rooms, edges=self.edges)


class Decision(BaseModel):
    """Stage 4 output: where to go."""

    view_id: int = Field(description="id of the chosen view")
    goal: Name = Field(description="the object or region in that view to go to")
    target_in_sight: bool = Field(description="true if the target itself is visible in the chosen view")
    reason: str = Field(description="short justification naming the evidence")


class PixelDecision(Decision):
    """A decision that places its own pixel (the frontier planner: the floor toward the chosen frontier);
    grounding keeps it. Not part of the LLM's reply schema, which is `Decision`'s."""

    pixel: tuple[int, int] = Field(description="(x, y) in the chosen view")


class VisitedRoom(BaseModel):
    room_type: str
    step: int = 0
    pose: list[float] | None = None


class PlanMemory(BaseModel):
    """What an agent remembers between planning calls (the ObjectNav loop passes it back in)."""

    visited_rooms: list[VisitedRoom] = Field(default_factory=list)
    tried_goals: list[str] = Field(default_factory=list, description="goals chosen before that did not find the target")
    step: int = 0
    occupancy: Any = Field(None, exclude=True, description="The frontier planner's occupancy map of the episode "
                           "(planner/frontier.py); kept in memory, not written out")

    def visited_types(self) -> set[str]:
        return {normalize_name(r.room_type) for r in self.visited_rooms}

    def describe(self) -> str:
        if not self.visited_rooms and not self.tried_goals:
            return "nothing yet (this is the first plan)"
        lines = [f"- visited a {r.room_type} (step {r.step})" for r in self.visited_rooms]
        lines += [f"- already went to a {g} without finding the target" for g in self.tried_goals]
        return "\n".join(lines)


GoalSource = Literal["mask", "box", "point", "floor_mask", "floor_box", "floor_heuristic", "frontier"]


class PixelGoal(BaseModel):
    """Stage 5 output: the pixel (x right, y down, integer = pixel centre) to hand to the PixNav policy."""

    view_id: int
    angle_deg: float = Field(description="turn to this heading (relative to view 0), then go to the pixel")
    pixel: tuple[int, int] = Field(description="(x, y) in the chosen view")
    query: str = Field(description="what was grounded (the goal object, or 'floor')")
    source: GoalSource = Field(description="how the pixel was found")
    box: list[float] | None = Field(None, description="[x0, y0, x1, y1] box, when the backend gave one")
    mask_pixels: int | None = Field(None, description="size of the mask the pixel is the centre of")
    backend: str = Field(description="grounding backend used (vlm, http, sim)")


class PlanResult(BaseModel):
    """Everything one planning call produced; embeds what is needed to reproduce it."""

    target: str
    planner: str
    perception: str
    grounding: str
    captions: list[Caption]
    summary: Summary
    graph: RoomGraph
    decision: Decision
    goal: PixelGoal
    templates: dict[str, str] = Field(description="prompt name -> version ref used (e.g. plan -> plan.v1)")
    usage: list[dict[str, Any]] = Field(default_factory=list, description="per-stage calls, cache hits, tokens, latency")
    scores: dict[int, float] | None = Field(None, description="'prior' planner: score per view id")
    config: dict[str, Any] = Field(default_factory=dict, description="The resolved planner config section of the run")

    def sight(self) -> str:
        """'in sight' only when the plan said so and grounding found it; a floor fallback says what happened."""
        if not self.decision.target_in_sight:
            return "not in sight"
        if self.goal.source.startswith("floor"):
            return "in sight by the plan, not found by grounding: going to the floor"
        return "in sight"
