"""Config section for where parallel work runs (`pixnav gen`, `pixnav eval`, `pixnav sweep-camera`)."""

from typing import Literal

from pydantic import Field

from pixnav_cli.config.sim import Section


class ExecutorConfig(Section):
    kind: Literal["local", "ray"] = Field(
        "local", description="local: worker processes on this machine; ray: Ray tasks on a cluster (pip install 'pixnav-cli[ray]')"
    )
    ray_address: str | None = Field(
        None, description="Ray cluster to join: auto (a running one), HOST:PORT, ray://HOST:PORT; null: RAY_ADDRESS, "
                          "else a cluster started on this machine, else a new local one"
    )
    ray_cpus_per_task: float = Field(1.0, gt=0.0, le=64.0, description="CPUs Ray reserves for each task (one house block or episode group)")
    ray_max_retries: int = Field(3, ge=0, le=100, description="Times Ray reruns a task whose worker or node died")
