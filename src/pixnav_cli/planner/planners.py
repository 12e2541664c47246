"""Stages 3 and 4: cluster views into a room graph, then decide where to go.

Planners behind `RoomPlanner`, registered by name (`planner.type` picks `llm` or `prior`; the ObjectNav
agent also picks `random`, `objectnav.planner`):
- `llm`: the LLM clusters and plans (prompts `cluster` and `plan`), replies validated and repaired.
- `prior`: no model. Adjacent views of the same room type form one room; each view is scored by the
  object-room prior of its room plus an exploration bonus for room types not in the memory; a visible
  target always wins (exploit). A tie goes to a view with an open doorway, then to the view nearest the
  robot's heading whose floor is open (the floor masks, where the panorama has them), else to the most
  free floor (`break_tie`); the reason states the scores and the rule that broke the tie.
- `random`: the exploration baseline. The `prior` planner's clusters and its rule for a target in sight,
  but otherwise a uniformly random view's floor, drawn from the caller's random stream (no commonsense,
  no memory).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Protocol

import numpy as np

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.planner.client import user_message
from pixnav_cli.planner.priors import canonical_room, mentions, room_prior
from pixnav_cli.planner.schemas import assignment_schema, decision_schema, room_labels
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import (
    Decision,
    Panorama,
    PlanMemory,
    RoomAssignment,
    RoomGraph,
    RoomNode,
    Summary,
    ViewRecord,
)


class RoomPlanner(Protocol):
    def cluster(self, summary: Summary) -> RoomGraph: ...

    def decide(self, target: str, summary: Summary, graph: RoomGraph, memory: PlanMemory,
               panorama: Panorama | None = None) -> Decision:
        """Where to go; `panorama` (the views the summary describes) is there for planners that look at
        more than the records (the `prior` planner's tie rule reads the floor masks)."""

    #: score per view id of the last decision, when the planner has them
    scores: dict[int, float] | None


#: name -> factory(cfg, session, rng); `rng` is the caller's random stream (an episode's), drawn from by
#: `random` only
PLANNERS: dict[str, Callable[[PlannerConfig, LLMSession, np.random.Generator | None], RoomPlanner]] = {}


def register_planner(name: str):
    def deco(factory):
        PLANNERS[name] = factory
        return factory

    return deco


def _records_json(summary: Summary) -> str:
    return "\n".join(v.model_dump_json() for v in summary.views)


def check_graph(graph: RoomGraph, view_ids: list[int]) -> None:
    """Every view in exactly one room, ids unique, current room and edges naming known rooms."""
    ids = [r.id for r in graph.rooms]
    if len(set(ids)) != len(ids):
        raise ValueError(f"room ids must be unique, got {ids}")
    seen = [v for r in graph.rooms for v in r.view_ids]
    if sorted(seen) != sorted(view_ids):
        raise ValueError(f"every view id {sorted(view_ids)} must be in exactly one room; the rooms hold {sorted(seen)}")
    if graph.current_room not in ids:
        raise ValueError(f"current_room '{graph.current_room}' is not one of the room ids {ids}")
    for edge in graph.edges:
        if len(edge) != 2 or not set(edge) <= set(ids):
            raise ValueError(f"each edge must be a pair of room ids from {ids}, got {edge}")


@register_planner("llm")
class LLMPlanner:
    def __init__(self, cfg: PlannerConfig, session: LLMSession, rng: np.random.Generator | None = None):
        self.cfg, self.session = cfg, session
        self.scores = None

    def cluster(self, summary: Summary) -> RoomGraph:
        """cluster.v2 asks for each view's room (a partition by construction); cluster.v1 for the room list."""
        tpl = self.session.prompts.get("cluster")
        ids = [v.id for v in summary.views]
        if tpl.version == 1:
            schema = RoomGraph.model_json_schema()
            prompt = self._cluster_prompt(tpl, summary, schema)
            return self.session.ask_json("llm", "cluster", tpl.ref, [user_message(prompt)], RoomGraph, lambda g: check_graph(g, ids))
        schema = assignment_schema(RoomAssignment, ids)
        prompt = self._cluster_prompt(tpl, summary, schema, rooms=", ".join(room_labels(len(ids))))

        def check(a: RoomAssignment) -> None:
            check_graph(a.to_graph(summary), ids)

        reply = self.session.ask_json("llm", "cluster", tpl.ref, [user_message(prompt)], RoomAssignment, check, schema)
        return reply.to_graph(summary)

    def _cluster_prompt(self, tpl, summary: Summary, schema: dict, **extra: str) -> str:
        return tpl.render(
            records=_records_json(summary),
            spacing_deg=f"{self.cfg.view_spacing_deg:g}",
            schema=json.dumps(schema, separators=(",", ":")),
            **extra,
        )

    def decide(self, target: str, summary: Summary, graph: RoomGraph, memory: PlanMemory,
               panorama: Panorama | None = None) -> Decision:
        tpl = self.session.prompts.get("plan")
        ids = [v.id for v in summary.views]
        request_schema = decision_schema(Decision, ids)
        schema = json.dumps(request_schema, separators=(",", ":"))
        prompt = tpl.render(
            target=target.replace("_", " "),
            records=_records_json(summary),
            graph=graph.model_dump_json(),
            memory=memory.describe(),
            schema=schema,
        )

        def check(d: Decision) -> None:
            if d.view_id not in ids:
                raise ValueError(f"view_id must be one of {ids}, got {d.view_id}")

        return self.session.ask_json("llm", "plan", tpl.ref, [user_message(prompt)], Decision, check, request_schema)


def closes_circle(angles_deg: list[float]) -> bool:
    """True if the last view is as close to the first (going on round 360 deg) as neighbouring views are."""
    if len(angles_deg) < 3:
        return False
    gaps = [b - a for a, b in zip(angles_deg, angles_deg[1:], strict=False)]
    return 360.0 - (angles_deg[-1] - angles_deg[0]) <= max(gaps) + 1e-6


def cluster_by_adjacency(summary: Summary) -> RoomGraph:
    """Runs of adjacent views with the same room type become one room; the longest run holds the robot."""
    views = sorted(summary.views, key=lambda v: (v.angle_deg % 360.0, v.id))
    n = len(views)
    types = [canonical_room(v.room_type) for v in views]
    groups: list[list[int]] = []
    for k in range(n):  # neighbours by heading
        if groups and types[k] == types[groups[-1][-1]]:
            groups[-1].append(k)
        else:
            groups.append([k])
    wraps = closes_circle([v.angle_deg % 360.0 for v in views])
    if len(groups) > 1 and types[groups[0][0]] == types[groups[-1][-1]] and wraps:
        groups[0] = groups.pop() + groups[0]  # the run that wraps round 360 deg
    # the robot stands in the largest run; other runs of that room type are taken to be the same room
    # (standing in a corridor, you see the corridor both ways)
    main = max(range(len(groups)), key=lambda i: (len(groups[i]), -i))
    main_type = types[groups[main][0]]
    merged = sorted(k for g in groups if types[g[0]] == main_type for k in g)
    groups = [merged if g is groups[main] else g for g in groups if g is groups[main] or types[g[0]] != main_type]
    rooms = [
        RoomNode(id=f"r{i}", room_type=types[g[0]], view_ids=[views[k].id for k in g]) for i, g in enumerate(groups)
    ]
    current = next(r for r in rooms if r.room_type == main_type)
    edges = [[current.id, r.id] for r in rooms if r.id != current.id]
    return RoomGraph(current_room=current.id, rooms=rooms, edges=edges)


def shows_doorway(view: ViewRecord) -> bool:
    return "doorway" in view.objects or "door" in view.objects


#: a view whose floor mask covers less of the image than this faces a wall or furniture up close
OPEN_FLOOR = 0.05


def off_heading_deg(view: ViewRecord) -> float:
    """How far the view turns from the robot's heading (view 0 looks straight ahead), degrees either way."""
    a = view.angle_deg % 360.0
    return min(a, 360.0 - a)


def break_tie(tied: list[int], summary: Summary, panorama: Panorama | None) -> tuple[int, str]:
    """The pick among equally scored views and the reason's words for it. A view showing an open doorway
    first (it leads on). Then the view nearest the robot's heading whose floor is open (>= OPEN_FLOOR of the
    image, from the floor masks where every tied view has one): going on the way it faces, not turning back,
    keeps the robot from pacing between two spots. If none is open, the most free floor. (Always the most
    free floor did worse in ObjectNav: docs/planner.md has the measurement.)"""
    if len(tied) == 1:
        return tied[0], ""
    records = {v.id: v for v in summary.views}
    doors = [i for i in tied if shows_doorway(records[i])]
    among = doors or tied
    floors = {i: panorama.views[i].free_floor for i in among} if panorama is not None else {}
    floors = floors if floors and None not in floors.values() else {}
    open_ = [i for i in among if floors.get(i, 1.0) >= OPEN_FLOOR]
    if open_:
        pick = min(open_, key=lambda i: (off_heading_deg(records[i]), i))
        rule = f"the nearest to the robot's heading ({off_heading_deg(records[pick]):g} deg off)"
        rule += f" with open floor ({floors[pick]:.0%} of the image)" if floors else " (no floor masks to compare)"
    else:
        pick = max(among, key=lambda i: (floors[i], -i))
        shares = ", ".join(f"view {i} {floors[i]:.0%}" for i in among)
        rule = (f"none has open floor ({shares}): the most" if len(set(floors.values())) > 1 else
                f"none has open floor ({shares}): the lowest id")
    if len(doors) == 1:
        rule = "it shows an open doorway"
    elif doors:
        rule = f"views {doors} show open doorways; of them {rule}"
    return pick, f"; tied with views {[i for i in tied if i != pick]}, view {pick} taken: {rule}"


@register_planner("prior")
class PriorPlanner:
    """Commonsense object-room priors plus an exploration bonus; deterministic, no model."""

    #: score multiplier for the room the robot stands in when the target is not in sight there
    CURRENT_ROOM_FACTOR = 0.5
    #: score multiplier for room types the memory says were searched already
    VISITED_FACTOR = 0.3
    #: bonus for a view that shows a doorway (it leads somewhere new)
    DOORWAY_BONUS = 0.1

    def __init__(self, cfg: PlannerConfig, session: LLMSession, rng: np.random.Generator | None = None):
        self.cfg = cfg
        self.scores: dict[int, float] | None = None

    def cluster(self, summary: Summary) -> RoomGraph:
        return cluster_by_adjacency(summary)

    def decide(self, target: str, summary: Summary, graph: RoomGraph, memory: PlanMemory,
               panorama: Panorama | None = None) -> Decision:
        visible = [v for v in summary.views if mentions(v.objects, target)]
        if visible:
            best = min(visible, key=lambda v: v.id)
            self.scores = {v.id: (1.0 if mentions(v.objects, target) else 0.0) for v in summary.views}
            return Decision(
                view_id=best.id,
                goal=target,
                target_in_sight=True,
                reason=f"a {target} is in sight in view {best.id} ({best.room_type}): go to it (exploit)",
            )
        visited = memory.visited_types()
        scores, notes = {}, {}
        for v in summary.views:
            room = graph.room_of(v.id)
            rtype = canonical_room(room.room_type if room else v.room_type)
            p = room_prior(target, rtype)
            score, why = p, [f"P({target}|{rtype})={p:.2f}"]
            if room is not None and room.id == graph.current_room:
                score *= self.CURRENT_ROOM_FACTOR
                why.append(f"robot's own room, target not seen there x{self.CURRENT_ROOM_FACTOR}")
            if rtype in visited:
                score *= self.VISITED_FACTOR
                why.append(f"visited x{self.VISITED_FACTOR}")
            elif room is None or room.id != graph.current_room:
                score += self.cfg.exploration_bonus
                why.append(f"unexplored +{self.cfg.exploration_bonus:g}")
            if shows_doorway(v):
                score += self.DOORWAY_BONUS
                why.append(f"doorway +{self.DOORWAY_BONUS:g}")
            scores[v.id], notes[v.id] = round(score, 4), why
        top = max(scores.values())
        best_id, tie = break_tie([i for i in scores if abs(scores[i] - top) < 1e-9], summary, panorama)
        self.scores = scores
        view = next(v for v in summary.views if v.id == best_id)
        return Decision(
            view_id=best_id,
            goal="floor",
            target_in_sight=False,
            reason=f"no {target} in sight; view {best_id} ({view.room_type}) scores {scores[best_id]:.2f} "
            f"[{', '.join(notes[best_id])}], the highest of {len(scores)} views{tie} (explore)",
        )


@register_planner("random")
class RandomPlanner:
    """Adjacency clusters; a target in sight is exploited as by the `prior` planner; otherwise a uniformly
    random view's floor (the caller's rng: the ObjectNav agent passes one seeded by the episode)."""

    def __init__(self, cfg: PlannerConfig, session: LLMSession, rng: np.random.Generator | None = None):
        self.prior = PriorPlanner(cfg, session)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.scores: dict[int, float] | None = None

    def cluster(self, summary: Summary) -> RoomGraph:
        return self.prior.cluster(summary)

    def decide(self, target: str, summary: Summary, graph: RoomGraph, memory: PlanMemory,
               panorama: Panorama | None = None) -> Decision:
        if any(mentions(v.objects, target) for v in summary.views):
            decision = self.prior.decide(target, summary, graph, memory, panorama)
            self.scores = self.prior.scores
            return decision
        ids = [v.id for v in summary.views]
        pick = int(ids[int(self.rng.integers(len(ids)))])
        self.scores = {i: float(i == pick) for i in ids}
        return Decision(view_id=pick, goal="floor", target_in_sight=False,
                        reason=f"no {target} in sight; view {pick} drawn uniformly from {len(ids)} views (random exploration)")
