"""The whole planner: perceive -> summarize -> cluster -> plan -> ground, one typed function per stage.

`plan()` is what `pixnav plan` and the ObjectNav agent call; the agent passes its `PlanMemory` back in
each time round its loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.errors import InputError, LLMError
from pixnav_cli.planner.client import (
    HttpChatClient,
    ReplyCache,
    endpoint_settings,
    no_endpoint_message,
    resolve_endpoint,
)
from pixnav_cli.planner.frontier import FrontierPlanner  # noqa: F401  (registers the 'frontier' planner)
from pixnav_cli.planner.grounding import ground, resolve_grounding
from pixnav_cli.planner.perception import perceive, resolve_perception, summarize
from pixnav_cli.planner.planners import PLANNERS
from pixnav_cli.planner.session import LLMSession
from pixnav_cli.planner.types import Panorama, PlanMemory, PlanResult
from pixnav_cli.sim.semantics import CATEGORIES

#: called after each stage with (stage name, its output), e.g. to print a panel
StageHook = Callable[[str, Any], None]


def roles_needed(cfg: PlannerConfig, source: str) -> set[str]:
    """Which model endpoints a run on a panorama from `source` ('images' | 'sim') will call.

    None at all for the `prior` planner with `sim` perception and grounding.
    """
    roles = set()
    if resolve_perception(cfg, source) == "vlm":
        roles |= {"vlm", "llm"}
    if cfg.type == "llm":
        roles.add("llm")
    if resolve_grounding(cfg, source).type == "vlm":
        roles.add("vlm")
    return roles


def offline_fallback(cfg: PlannerConfig, source: str, keep_type: bool = False) -> tuple[PlannerConfig, str | None]:
    """What runs where no server is configured. Camera images with `perception: auto` and no VLM: the learned
    perception (the shipped segmenter, or `planner.segmenter`). The `llm` planner with no LLM: the `prior`
    planner (unless `keep_type`: the planner was asked for by name). Returns the config to run and the one
    line that says what changed (None when nothing did)."""
    from pixnav_cli.segmentation.model import segmenter_path

    def configured(role: str) -> bool:
        ep = resolve_endpoint(cfg, role)
        return bool(ep.base_url and ep.model)

    update: dict[str, Any] = {}
    if source == "images" and cfg.perception == "auto" and not configured("vlm") and segmenter_path(cfg.segmenter).is_file():
        update["perception"] = "learned"
    if cfg.type == "llm" and not keep_type and not configured("llm") and (source == "sim" or update):
        update["type"] = "prior"
    if not update:
        return cfg, None
    used = [w for k, w in (("perception", "learned perception (a segmenter trained on our simulated houses, "
                                          "docs/perception.md)"), ("type", "the prior planner")) if k in update]
    note = f"no model server configured: {' and '.join(used)}; set planner.llm (and planner.vlm) for the model pipeline"
    return cfg.model_copy(update=update), note


def check_endpoints(cfg: PlannerConfig, source: str) -> None:
    """Fail before any work (such as building a house) if a needed endpoint is not configured."""
    for role in sorted(roles_needed(cfg, source)):
        ep = resolve_endpoint(cfg, role)
        if not ep.base_url or not ep.model:
            raise LLMError(no_endpoint_message(role))


def check_target(target: str, cfg: PlannerConfig, source: str) -> str | None:
    """Refuse, before any work, a target the run's ground-truth stages cannot know (sim captions or
    grounding, the prior planner: they know the simulator's categories only). For a run where only models
    read it, an unknown target is free text: returns a note saying so (None for a known category)."""
    name = target.strip().lower().replace(" ", "_")
    if not name:
        raise InputError("the target is empty: name an object, for example --target bed")
    if name in CATEGORIES:
        return None
    fixed = [what for what, used in (("sim perception", resolve_perception(cfg, source) == "sim"),
                                     ("learned perception", resolve_perception(cfg, source) == "learned"),
                                     ("sim grounding", resolve_grounding(cfg, source).type == "sim"),
                                     ("learned grounding", resolve_grounding(cfg, source).type == "learned"),
                                     ("the prior planner", cfg.type == "prior")) if used]
    if fixed:
        raise InputError(f"unknown target '{target}': {' and '.join(fixed)} know only {', '.join(CATEGORIES)}; "
                         "pick one of those, or plan on images with a VLM for free-text targets")
    return f"'{target}' is not a category of the simulated houses: the models read it as free text"


def build_session(cfg: PlannerConfig, panorama: Panorama, transport: Any = None) -> LLMSession:
    """Clients for just the endpoints this run needs; fails before any work if one is not configured."""
    check_endpoints(cfg, panorama.source)
    cache = ReplyCache(cfg.cache_dir) if cfg.cache else None
    clients: dict[str, HttpChatClient] = {}
    for role in sorted(roles_needed(cfg, panorama.source)):
        clients[role] = HttpChatClient(
            resolve_endpoint(cfg, role), role=role, cache=cache, transport=transport, settings=endpoint_settings(cfg, role)
        )
    return LLMSession(cfg, llm=clients.get("llm"), vlm=clients.get("vlm"))


def plan(
    target: str,
    panorama: Panorama,
    cfg: PlannerConfig,
    memory: PlanMemory | None = None,
    session: LLMSession | None = None,
    on_stage: StageHook | None = None,
    *,
    planner: str | None = None,
    rng: np.random.Generator | None = None,
) -> PlanResult:
    """Run the five stages on one panorama and return every intermediate result plus the pixel goal.

    `planner` names a registered planner (default `cfg.type`; the ObjectNav agent passes `random`, which
    runs with the `prior` planner's config); `rng` is the random stream a planner may draw from."""
    if not panorama.views:
        raise InputError("the panorama has no views: give at least one image or --sim-seed")
    target = target.strip().lower().replace(" ", "_")
    if not target:
        raise InputError("no target given: pass --target, e.g. --target bed")
    memory = memory or PlanMemory()
    session = session or build_session(cfg, panorama)
    hook = on_stage or (lambda name, value: None)
    name = planner or cfg.type
    room_planner = PLANNERS[name](cfg, session, rng)
    if hasattr(room_planner, "check_panorama"):  # a planner that needs more than images says so before any call
        room_planner.check_panorama(panorama)

    captions = perceive(panorama, cfg, session)
    hook("perceive", captions)
    summary = summarize(captions, panorama, cfg, session)
    hook("summarize", summary)
    graph = room_planner.cluster(summary)
    hook("cluster", graph)
    decision = room_planner.decide(target, summary, graph, memory, panorama)
    hook("plan", decision)
    goal = ground(decision, panorama, cfg, session)
    hook("ground", goal)
    return PlanResult(
        target=target,
        planner=name,
        perception=resolve_perception(cfg, panorama.source),
        grounding=goal.backend,
        captions=captions,
        summary=summary,
        graph=graph,
        decision=decision,
        goal=goal,
        templates=dict(sorted(session.prompts.used.items())),
        usage=session.usage,
        scores=room_planner.scores,
        config={**cfg.model_dump(mode="json"), "type": name},
    )
