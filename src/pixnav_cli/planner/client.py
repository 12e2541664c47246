"""One httpx client for OpenAI-compatible chat completions, with retries, a reply cache and replay.

`ChatBackend` is the small interface the pipeline talks to; `HttpChatClient` speaks HTTP to any
OpenAI-compatible server (Ollama, vLLM, llama.cpp server, LM Studio, OpenAI, Azure), `ReplayChatClient`
answers from a saved trace with no server at all.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any, Protocol

from pydantic import BaseModel, Field

from pixnav_cli.config.planner import EndpointConfig, PlannerConfig
from pixnav_cli.errors import LLMError

#: response_format modes, strongest first; a server that rejects one gets the next
JSON_MODES = ("schema", "object", "none")


class ChatRequest(BaseModel):
    """What is sent to /chat/completions (minus the key and the transport details)."""

    model: str
    messages: list[dict[str, Any]]
    schema_name: str | None = Field(None, description="Stage name, used as the json_schema name")
    json_schema: dict[str, Any] | None = Field(None, description="JSON schema the reply must follow, if any")
    temperature: float = 0.0
    max_tokens: int = 1024

    def key(self, base_url: str) -> str:
        """Cache/replay key: a hash of everything that determines the reply."""
        blob = json.dumps({"base_url": base_url.rstrip("/"), **self.model_dump()}, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


class ChatReply(BaseModel):
    text: str
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    cached: bool = False
    attempts: int = 1
    json_mode: str = "none"


class ChatBackend(Protocol):
    base_url: str
    model: str

    def complete(self, request: ChatRequest) -> ChatReply: ...


def png_data_url(rgb: Any) -> str:
    """(H, W, 3) uint8 RGB -> `data:image/png;base64,...` (what OpenAI-compatible servers accept)."""
    import cv2
    import numpy as np

    arr = np.ascontiguousarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise LLMError(f"image must be (H, W, 3) uint8 RGB, got {arr.shape} {arr.dtype}: convert it before planning")
    ok, buf = cv2.imencode(".png", arr[:, :, ::-1])
    if not ok:
        raise LLMError("could not PNG-encode an image for the VLM: check the image array")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode()


def fit_image(rgb: Any, max_side: int) -> tuple[Any, float]:
    """The image shrunk (INTER_AREA) so its longer side is <= max_side, and the factor applied (<= 1)."""
    import cv2

    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    if scale == 1.0:
        return rgb, 1.0
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), scale


def user_message(text: str, images: list[Any] = ()) -> dict[str, Any]:
    """A user turn: text only, or a text part followed by image parts as base64 data URLs."""
    if not images:
        return {"role": "user", "content": text}
    parts: list[dict[str, Any]] = [{"type": "text", "text": text}]
    parts += [{"type": "image_url", "image_url": {"url": png_data_url(img)}} for img in images]
    return {"role": "user", "content": parts}


def elide_images(messages: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Messages with each data URL replaced by its hash and size (for traces and panels)."""
    out = []
    for msg in messages:
        content = msg.get("content")
        if isinstance(content, list):
            parts = []
            for part in content:
                url = part.get("image_url", {}).get("url", "") if part.get("type") == "image_url" else ""
                if url.startswith("data:"):
                    digest = hashlib.sha256(url.encode()).hexdigest()[:16]
                    part = {"type": "image_url", "image_url": {"url": f"<image sha256:{digest} {len(url)} chars>"}}
                parts.append(part)
            msg = {**msg, "content": parts}
        out.append(msg)
    return out


class ReplyCache:
    """One JSON file per request key under `planner.cache_dir`."""

    def __init__(self, directory: str | Path):
        self.dir = Path(directory).expanduser()

    def _path(self, key: str) -> Path:
        return self.dir / key[:2] / f"{key}.json"

    def get(self, key: str) -> ChatReply | None:
        path = self._path(key)
        if not path.is_file():
            return None
        try:
            return ChatReply.model_validate_json(path.read_text())
        except ValueError:
            return None  # a torn or foreign file is a miss, and is overwritten

    def put(self, key: str, reply: ChatReply) -> None:
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(reply.model_dump_json())
        os.replace(tmp, path)


def _error_text(resp: Any) -> str:
    try:
        body = resp.json()
    except ValueError:
        return resp.text[:200].strip()
    err = body.get("error", body) if isinstance(body, dict) else body
    if isinstance(err, dict):
        return str(err.get("message") or err)[:200]
    return str(err)[:200]


def response_format(mode: str, name: str | None, schema: dict[str, Any] | None) -> dict[str, Any] | None:
    if schema is None or mode == "none":
        return None
    if mode == "object":
        return {"type": "json_object"}
    return {"type": "json_schema", "json_schema": {"name": name or "reply", "schema": schema, "strict": False}}


class HttpChatClient:
    """POST {base_url}/chat/completions with retries on timeouts, 429 and 5xx, and a reply cache."""

    def __init__(self, endpoint: EndpointConfig, role: str = "llm", cache: ReplyCache | None = None, transport: Any = None):
        import httpx

        if not endpoint.base_url or not endpoint.model:
            raise LLMError(no_endpoint_message(role))
        self.endpoint = endpoint
        self.role = role
        self.base_url = endpoint.base_url.rstrip("/")
        self.model = endpoint.model
        self.cache = cache
        self.json_mode = endpoint.json_mode
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(endpoint.api_key_env, "") if endpoint.api_key_env else ""
        if key:
            headers["Authorization"] = f"Bearer {key}"
        self._http = httpx.Client(timeout=endpoint.timeout_s, headers=headers, transport=transport)

    def close(self) -> None:
        self._http.close()

    def list_models(self) -> list[str]:
        """Model ids from GET /models (empty if the server does not say)."""
        try:
            resp = self._http.get(f"{self.base_url}/models")
            data = resp.json().get("data", []) if resp.status_code == 200 else []
        except Exception:  # best effort, only used to improve an error message
            return []
        return [str(m.get("id")) for m in data if isinstance(m, dict) and m.get("id")]

    def complete(self, request: ChatRequest) -> ChatReply:
        key = request.key(self.base_url)
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None:
                return hit.model_copy(update={"cached": True, "latency_s": 0.0})
        reply = self._post_with_retries(request)
        if self.cache is not None:
            self.cache.put(key, reply)
        return reply

    def _payload(self, request: ChatRequest) -> dict[str, Any]:
        payload: dict[str, Any] = {
            "model": request.model,
            "messages": request.messages,
            "temperature": request.temperature,
            "max_tokens": request.max_tokens,
            "stream": False,
        }
        fmt = response_format(self.json_mode, request.schema_name, request.json_schema)
        if fmt is not None:
            payload["response_format"] = fmt
        return payload

    def _post_with_retries(self, request: ChatRequest) -> ChatReply:
        import httpx

        url = f"{self.base_url}/chat/completions"
        retries = self.endpoint.max_retries
        start = time.perf_counter()
        attempt = 0
        last = ""
        while True:
            attempt += 1
            delay = self.endpoint.backoff_s * 2 ** (attempt - 1)
            try:
                resp = self._http.post(url, json=self._payload(request))
            except httpx.ConnectError:
                raise LLMError(
                    f"cannot connect to {self.base_url} (planner.{self.role}): start the server (for Ollama: "
                    f"`ollama serve`) or fix --set planner.{self.role}.base_url=URL"
                ) from None
            except (httpx.TimeoutException, httpx.RemoteProtocolError, httpx.ReadError) as exc:
                last = f"{type(exc).__name__} after {self.endpoint.timeout_s:g} s"
                if attempt <= retries:
                    time.sleep(delay)
                    continue
                raise LLMError(
                    f"{self.base_url} did not answer ({last}) in {attempt} tries: raise "
                    f"planner.{self.role}.timeout_s or planner.{self.role}.max_retries, or use a smaller model"
                ) from None
            if resp.status_code == 200:
                return self._parse(resp, attempt, time.perf_counter() - start)
            if resp.status_code == 400 and self._downgrade(resp):
                attempt -= 1
                continue
            if resp.status_code == 429 or resp.status_code >= 500:
                last = f"HTTP {resp.status_code}: {_error_text(resp)}"
                if attempt <= retries:
                    time.sleep(_retry_after(resp, delay))
                    continue
                raise LLMError(
                    f"{self.base_url} kept failing ({last}) after {retries} retries: try again later or raise "
                    f"planner.{self.role}.max_retries"
                )
            raise self._client_error(resp)

    def _downgrade(self, resp: Any) -> bool:
        """A 400 that blames response_format: retry with the next weaker JSON mode."""
        text = _error_text(resp).lower()
        if self.json_mode == "none" or not any(w in text for w in ("response_format", "json_schema", "json_object")):
            return False
        self.json_mode = JSON_MODES[JSON_MODES.index(self.json_mode) + 1]
        return True

    def _client_error(self, resp: Any) -> LLMError:
        code, text = resp.status_code, _error_text(resp)
        env = self.endpoint.api_key_env
        if code in (401, 403):
            has_key = bool(env and os.environ.get(env))
            fix = f"check the key in ${env}" if has_key else f"export {env or 'OPENAI_API_KEY'}=<your key>"
            return LLMError(
                f"{self.base_url} rejected the request as unauthorised (HTTP {code}: {text}): {fix} "
                f"(planner.{self.role}.api_key_env names the variable)"
            )
        if code == 404 and "model" in text.lower():
            models = self.list_models()
            known = f"; the server lists: {', '.join(models[:12])}" if models else ""
            return LLMError(
                f"model '{self.model}' not found at {self.base_url}: pull it (for Ollama: `ollama pull {self.model}`) "
                f"or pick another with --set planner.{self.role}.model=NAME{known}"
            )
        if code == 404:
            return LLMError(
                f"no chat-completions endpoint at {self.base_url}/chat/completions (HTTP 404): base_url "
                f"should end in /v1, e.g. --set planner.{self.role}.base_url=http://localhost:11434/v1"
            )
        return LLMError(f"{self.base_url} refused the request (HTTP {code}: {text}): check planner.{self.role} settings")

    def _parse(self, resp: Any, attempts: int, latency: float) -> ChatReply:
        try:
            body = resp.json()
            message = body["choices"][0]["message"]
            text = message.get("content") or ""
        except (ValueError, KeyError, IndexError, TypeError):
            raise LLMError(
                f"{self.base_url} answered 200 but not in the chat-completions format: is base_url an "
                f"OpenAI-compatible /v1 endpoint? (got {resp.text[:120]!r})"
            ) from None
        if isinstance(text, list):  # some servers return content parts
            text = "".join(p.get("text", "") for p in text if isinstance(p, dict))
        usage = body.get("usage") or {}
        return ChatReply(
            text=str(text),
            prompt_tokens=int(usage.get("prompt_tokens") or 0),
            completion_tokens=int(usage.get("completion_tokens") or 0),
            latency_s=latency,
            attempts=attempts,
            json_mode=self.json_mode,
        )


def _retry_after(resp: Any, default: float) -> float:
    value = resp.headers.get("retry-after", "")
    try:
        return min(float(value), 30.0)
    except ValueError:
        return default


class ReplayChatClient:
    """Answers requests from the replies saved in a trace, keyed by the request hash."""

    def __init__(self, base_url: str, model: str, replies: dict[str, list[ChatReply]]):
        self.base_url = base_url.rstrip("/")
        self.model = model
        self._replies = {k: list(v) for k, v in replies.items()}

    def complete(self, request: ChatRequest) -> ChatReply:
        key = request.key(self.base_url)
        queue = self._replies.get(key)
        if not queue:
            raise LLMError(
                "the trace has no reply for a request this run makes (the prompts, images, model or config "
                "differ from the traced run): replay with the same pixnav version and prompts, or re-run live"
            )
        reply = queue.pop(0) if len(queue) > 1 else queue[0]
        return reply.model_copy(update={"cached": True, "latency_s": 0.0})


def resolve_endpoint(cfg: PlannerConfig, role: str) -> EndpointConfig:
    """The endpoint a role really uses.

    `llm`: empty base_url/model are filled from $PIXNAV_LLM_URL / $PIXNAV_LLM_MODEL. `vlm`: an empty
    base_url means "the llm's server with all its settings", optionally with the vlm's own model.
    """
    llm = cfg.llm.model_copy(
        update={
            "base_url": cfg.llm.base_url or os.environ.get("PIXNAV_LLM_URL", ""),
            "model": cfg.llm.model or os.environ.get("PIXNAV_LLM_MODEL", ""),
        }
    )
    if role == "llm":
        return llm
    if cfg.vlm.base_url:
        return cfg.vlm.model_copy(update={"model": cfg.vlm.model or llm.model})
    return llm.model_copy(update={"model": cfg.vlm.model or llm.model})


def no_endpoint_message(role: str = "llm") -> str:
    return (
        f"no {role.upper()} endpoint configured (planner.{role}.base_url/model are empty): point pixnav at an "
        "OpenAI-compatible server, e.g. a local Ollama with a vision model: `ollama pull qwen2.5vl`, then "
        "`pixnav --set planner.llm.base_url=http://localhost:11434/v1 --set planner.llm.model=qwen2.5vl plan ...` "
        "(or export PIXNAV_LLM_URL and PIXNAV_LLM_MODEL); or plan offline in the simulator with "
        "--sim-seed N --planner prior"
    )
