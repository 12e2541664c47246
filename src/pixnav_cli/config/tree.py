"""The one config tree shared by every pixnav command.

Sections live in their own modules (one per domain); this module only assembles them. To add a section,
define it in `config/<domain>.py` as a `Section` subclass and add one field here.
"""

from pydantic import Field

from pixnav_cli.config.gen import GenConfig
from pixnav_cli.config.sim import (
    ActionsConfig,
    AgentConfig,
    CameraConfig,
    RenderConfig,
    SceneConfig,
    Section,
)


class PixnavConfig(Section):
    """Everything a pixnav run uses. Precedence: defaults < --config FILE < --set a.b=v < command flags."""

    camera: CameraConfig = Field(default_factory=CameraConfig, description="The agent's RGB camera")
    actions: ActionsConfig = Field(default_factory=ActionsConfig, description="The discrete action space")
    agent: AgentConfig = Field(default_factory=AgentConfig, description="The agent's body")
    scene: SceneConfig = Field(default_factory=SceneConfig, description="Procedural house generation")
    render: RenderConfig = Field(default_factory=RenderConfig, description="Rendering backend")
    gen: GenConfig = Field(default_factory=GenConfig, description="Expert trajectory generation")
