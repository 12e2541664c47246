"""Zero-shot object navigation: the hierarchical agent (panorama -> planner -> pixel goal -> PixNav policy ->
replan) and its evaluation (`pixnav eval --task objectnav`), plus the planner's room-localization and
room-clustering scores against the house's ground truth (`pixnav eval --task planner`).

Modules: `goals` (the episode set and the goal's viewpoints), `rules` (success rules), `agent` (the loop
and its trace), `benchmark` (the agent's run on the episode harness and its report), `planner_eval`
(cluster-stage scores, also on the harness), `replay` (episode videos and trajectory maps).
No heavy imports here.
"""
