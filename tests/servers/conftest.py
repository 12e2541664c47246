"""A real llama-cpp-python OpenAI-compatible server on 127.0.0.1, serving the tiny model this suite writes.

`make test-servers` builds the server into .venv-servers (PIXNAV_LLAMA_SERVER_PYTHON points elsewhere).
These tests never skip: a server that cannot be found or started fails them, with the fix in the message.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.procs import free_port, stop
from tests.servers.tiny_model import write_tiny_model

ROOT = Path(__file__).resolve().parents[2]
MODEL_NAME = "tiny"


def server_python() -> Path:
    path = Path(os.environ.get("PIXNAV_LLAMA_SERVER_PYTHON", ROOT / ".venv-servers" / "bin" / "python"))
    if not path.exists():
        pytest.fail(f"no llama-cpp-python server at {path}: run `make test-servers` (it builds one), or point "
                    "PIXNAV_LLAMA_SERVER_PYTHON at a Python that has llama-cpp-python[server]")
    return path


@pytest.fixture(scope="session")
def llama_server(tmp_path_factory):
    """URL (up to /v1) of a running server; stopped (SIGTERM, then SIGKILL) after the session."""
    python = server_python()
    model = write_tiny_model(tmp_path_factory.mktemp("model") / "tiny.gguf")
    port = free_port()
    log = tmp_path_factory.mktemp("server") / "server.log"
    cmd = [str(python), "-m", "llama_cpp.server", "--model", str(model), "--model_alias", MODEL_NAME, "--host", "127.0.0.1",
           "--port", str(port), "--n_ctx", "32768", "--n_threads", "1"]
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/v1"
    try:
        deadline = time.monotonic() + 120
        while True:
            if proc.poll() is not None:
                pytest.fail(f"llama-cpp-python server exited with {proc.returncode}:\n{log.read_text()[-2000:]}")
            try:
                if httpx.get(f"{url}/models", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"llama-cpp-python server did not answer in 120 s:\n{log.read_text()[-2000:]}")
            time.sleep(0.2)
        yield url
    finally:
        stop(proc)
        sys.stderr.write(f"llama-cpp-python server log: {log}\n")
