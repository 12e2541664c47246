"""Config section for the foundation-model planner (`pixnav plan`)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, create_model, model_validator

from pixnav_cli.config.sim import Section

#: which kind of server an endpoint is; it sets the JSON mode and the token-limit field (docs/planner.md)
ServerFamily = Literal["auto", "openai", "azure", "llamacpp", "vllm", "ollama", "other"]
#: how JSON is asked for: OpenAI's json_schema (which Ollama's /v1 turns into its native `format`); llama.cpp's
#: json_object with a schema; vLLM's structured_outputs; plain json_object; or none (prompt + repair only)
JsonMode = Literal["auto", "json_schema", "json_object_schema", "vllm", "json_object", "none"]


#: json_mode values before 0.x's per-family modes, as stored in old checkpoints, stores and reports
LEGACY_JSON_MODES = {"schema": "json_schema", "object": "json_object"}


class _Endpoint(Section):
    @model_validator(mode="before")
    @classmethod
    def _legacy_json_mode(cls, data: Any) -> Any:
        mode = data.get("json_mode") if isinstance(data, dict) else None
        if isinstance(mode, str) and mode in LEGACY_JSON_MODES:
            data = {**data, "json_mode": LEGACY_JSON_MODES[data["json_mode"]]}
        return data


class EndpointConfig(_Endpoint):
    """One OpenAI-compatible chat-completions endpoint (Ollama, vLLM, llama.cpp server, LM Studio, OpenAI, Azure)."""

    base_url: str = Field(
        "",
        description="Server URL up to /v1, e.g. http://localhost:11434/v1 (Ollama); empty means not configured "
        "(PIXNAV_LLM_URL fills it in)",
    )
    model: str = Field("", description="Model name on that server, e.g. qwen2.5vl; empty uses PIXNAV_LLM_MODEL")
    api_key_env: str = Field(
        "OPENAI_API_KEY",
        description="Name of the environment variable holding the API key (never the key itself); unset or empty sends no key",
    )
    server: ServerFamily = Field(
        "auto",
        description="Server family: openai, azure, llamacpp (llama-server and llama-cpp-python), vllm, ollama or other; "
        "'auto' guesses from the URL (api.openai.com, *.openai.azure.com, port 11434) and else 'other'",
    )
    timeout_s: float = Field(120.0, gt=0.0, le=3600.0, description="Deadline per request, from connecting to the last byte, seconds")
    max_retries: int = Field(3, ge=0, le=20, description="Retries on timeouts, dropped connections, HTTP 429 and 5xx, with exponential backoff")
    backoff_s: float = Field(1.0, ge=0.0, le=60.0, description="First retry delay, seconds (doubles each retry; Retry-After wins)")
    json_mode: JsonMode = Field(
        "auto",
        description="How JSON replies are asked for; 'auto' uses the server family's mode. A refused mode (HTTP 400, 422, "
        "or a 500 that names the field) falls back to the next weaker one, remembered per endpoint",
    )
    max_tokens_field: Literal["auto", "max_tokens", "max_completion_tokens"] = Field(
        "auto",
        description="Field carrying the reply-length limit: 'auto' sends max_completion_tokens to OpenAI and Azure, "
        "max_tokens elsewhere, and switches when the server names the other",
    )
    temperature: float = Field(0.0, ge=0.0, le=2.0, description="Sampling temperature (0 makes cached replays meaningful)")
    max_tokens: int = Field(1024, ge=16, le=32768, description="Most tokens per reply (a reply cut off there is retried with twice the limit, once)")


def _inheriting(model: type[_Endpoint], name: str, parent: str) -> type[_Endpoint]:
    """`model` with every field optional: None (or an empty string) means "the value in `parent`"."""
    fields: dict = {}
    for field, info in model.model_fields.items():
        kind = Annotated[info.annotation, *info.metadata] if info.metadata else info.annotation
        fields[field] = (kind | None, Field(None, description=f"{info.description} (null: same as {parent}.{field})"))
    return create_model(name, __base__=_Endpoint, __doc__=f"{model.__doc__} Unset fields take {parent}'s values.", **fields)


#: the vision endpoint: any field left null is the llm's, so one server serves both roles with one set of settings
VlmEndpointConfig = _inheriting(EndpointConfig, "VlmEndpointConfig", "planner.llm")


class VlmGroundingConfig(Section):
    type: Literal["vlm"] = Field("vlm", description="Ask the VLM for the goal's bounding box as JSON (Qwen2.5-VL style)")


class HttpGroundingConfig(Section):
    type: Literal["http"] = Field("http", description="POST the image and a text query to a detection/segmentation service")
    url: str = Field("", description="Full URL of the service, e.g. http://localhost:8000/detect (see docs/planner.md)")
    timeout_s: float = Field(60.0, gt=0.0, le=600.0, description="Per-request timeout, seconds")
    min_score: float = Field(0.25, ge=0.0, le=1.0, description="Detections below this score are ignored")


class SimGroundingConfig(Section):
    type: Literal["sim"] = Field("sim", description="Ground-truth instance masks from the simulator")
    min_pixels: int = Field(20, ge=1, description="An object needs this many visible pixels to count as seen")


class LearnedGroundingConfig(Section):
    type: Literal["learned"] = Field("learned", description="The learned segmenter's masks (planner.segmenter)")


class AutoGroundingConfig(Section):
    type: Literal["auto"] = Field("auto", description="'learned' with learned perception, else 'sim' for simulator "
                                  "panoramas and 'vlm' for camera images")


GroundingConfig = Annotated[
    VlmGroundingConfig | HttpGroundingConfig | SimGroundingConfig | LearnedGroundingConfig | AutoGroundingConfig,
    Field(discriminator="type"),
]


class PlannerConfig(Section):
    type: Literal["llm", "prior", "frontier"] = Field(
        "llm", description="'llm' (an LLM clusters rooms and plans), 'prior' (object-room priors + exploration bonus, "
        "no model) or 'frontier' (the nearest frontier of a depth occupancy map; needs depth, no model)"
    )
    perception: Literal["auto", "vlm", "sim", "learned"] = Field(
        "auto", description="'vlm' captions images, 'sim' renders ground-truth labels as captions, 'learned' lists what "
        "the shipped segmenter sees (no server), 'auto' picks by input (sim for simulator panoramas, vlm for images)"
    )
    grounding: GroundingConfig = Field(
        default_factory=AutoGroundingConfig,
        description="Turns the chosen object into a pixel: {type: vlm} | {type: http, url: ...} | {type: sim} | "
        "{type: learned} | {type: auto}",
    )
    segmenter: str = Field("", description="The learned perception's checkpoint (a .safetensors file from `make "
                           "perception`); empty uses the shipped assets/perception.safetensors")
    learned_min_pixels: int = Field(
        150, ge=1, description="Learned perception: a category needs this many pixels (at 160x120; scaled with the "
        "image) to count as seen in a view"
    )
    llm: EndpointConfig = Field(default_factory=EndpointConfig, description="The text LLM (summarize, cluster, plan)")
    vlm: VlmEndpointConfig = Field(
        default_factory=VlmEndpointConfig, description="The vision model (perceive, vlm grounding); null fields are the llm's"
    )
    cache: bool = Field(True, description="Cache replies keyed by the full request, so re-running a plan costs nothing")
    cache_dir: str = Field("~/.cache/pixnav/llm", description="Where cached replies live (one JSON file per request)")
    prompts_dir: str = Field("", description="Directory of prompt templates; empty uses the packaged prompts/")
    prompt_versions: dict[str, int] = Field(
        default_factory=dict, description="Pin template versions, e.g. {plan: 1}; unpinned templates use their highest version"
    )
    num_views: int = Field(6, ge=1, le=36, description="Panorama views captured by turning in place")
    view_spacing_deg: float = Field(60.0, gt=0.0, le=180.0, description="Turn between panorama views, degrees (CCW)")
    max_repair_attempts: int = Field(2, ge=0, le=10, description="Re-asks with the validation error quoted back after a malformed reply")
    max_objects: int = Field(12, ge=1, le=50, description="Most objects the VLM is asked to list per view")
    vlm_max_side_px: int = Field(
        768, ge=64, le=4096, description="Images sent to the VLM are shrunk so their longer side is at most this, pixels (boxes are scaled back)"
    )
    parallel_requests: int = Field(
        1, ge=1, le=32, description="Views perceived at once (1 = one by one; raise it for batching servers such as vLLM)"
    )
    exploration_bonus: float = Field(
        0.3, ge=0.0, le=2.0, description="'prior' planner: score added for rooms not in the memory of visited rooms"
    )
