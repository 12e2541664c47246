"""The one config tree shared by every pixnav command.

Sections live in their own modules (one per domain); this module only assembles them. To add a section,
define it in `config/<domain>.py` as a `Section` subclass and add one field here.
"""

from pydantic import Field

from pixnav_cli.config.eval import EvalConfig
from pixnav_cli.config.executor import ExecutorConfig
from pixnav_cli.config.gen import GenConfig
from pixnav_cli.config.objectnav import ObjectNavConfig
from pixnav_cli.config.planner import PlannerConfig
from pixnav_cli.config.policy import ModelConfig, TrainConfig
from pixnav_cli.config.robot import RobotConfig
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
    model: ModelConfig = Field(default_factory=ModelConfig, description="The PixNav policy network")
    train: TrainConfig = Field(default_factory=TrainConfig, description="Policy training (pixnav train)")
    eval: EvalConfig = Field(default_factory=EvalConfig, description="Pixel-goal evaluation (pixnav eval, pixnav sweep-camera)")
    planner: PlannerConfig = Field(default_factory=PlannerConfig, description="The VLM/LLM planner (pixnav plan)")
    robot: RobotConfig = Field(default_factory=RobotConfig, description="Robot, camera and safety limits (pixnav drive)")
    objectnav: ObjectNavConfig = Field(
        default_factory=ObjectNavConfig, description="Zero-shot object navigation (pixnav eval --task objectnav|planner)"
    )
    executor: ExecutorConfig = Field(
        default_factory=ExecutorConfig, description="Where gen, eval and sweep-camera run their parallel work (local or Ray)"
    )
