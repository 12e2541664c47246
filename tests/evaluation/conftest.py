"""Small evaluation configs: few houses (house builds dominate), few episodes, short episodes."""


from pixnav_cli.config import load_config


def small_cfg(**flags):
    base = {"eval.houses": 3, "eval.episodes": 3, "eval.levels": ["1-3"], "eval.workers": 1}
    return load_config(flags={**base, **flags})
