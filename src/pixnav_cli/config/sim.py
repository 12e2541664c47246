"""Config sections for the camera, the action space, the agent body, the houses, and rendering."""

from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Section(BaseModel):
    """Base for every config section: unknown keys are errors, assignments are validated, numbers are
    finite (an inf or nan would not survive the JSON a worker receives), and a boolean is not a number
    (pydantic would read `true` as 1)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_as_number(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for name, value in data.items():
            if isinstance(value, bool) and name in cls.model_fields:
                annotation = cls.model_fields[name].annotation
                kinds = {get_args(k)[0] if get_origin(k) is Annotated else k for k in get_args(annotation)} or {annotation}
                if kinds & {int, float} and bool not in kinds:
                    data[name] = str(value).lower()  # fails number validation, with the field's own name
        return data


class CameraConfig(Section):
    height_m: float = Field(0.88, gt=0.05, le=2.5, description="Camera height above the floor, metres")
    hfov_deg: float = Field(79.0, ge=20.0, le=150.0, description="Horizontal field of view, degrees")
    width: int = Field(160, ge=16, le=1280, description="Image width, pixels")
    height: int = Field(120, ge=16, le=960, description="Image height, pixels")
    pitch_deg: float = Field(0.0, ge=-60.0, le=60.0, description="Initial camera pitch, degrees (+ looks up)")
    near_m: float = Field(0.05, gt=0.0, le=1.0, description="Near clipping plane, metres")
    far_m: float = Field(20.0, gt=1.0, le=100.0, description="Far clipping plane, metres (depth saturates here)")

    @model_validator(mode="after")
    def _check(self) -> "CameraConfig":
        if self.near_m >= self.far_m:
            raise ValueError("camera.near_m must be smaller than camera.far_m")
        return self


class ActionsConfig(Section):
    forward_m: float = Field(0.25, gt=0.0, le=1.0, description="MoveAhead step length, metres")
    turn_deg: float = Field(30.0, gt=0.0, le=180.0, description="TurnLeft/TurnRight angle, degrees")
    tilt_deg: float = Field(15.0, gt=0.0, le=90.0, description="LookUp/LookDown angle, degrees")
    min_pitch_deg: float = Field(-45.0, ge=-90.0, le=0.0, description="Lowest camera pitch, degrees")
    max_pitch_deg: float = Field(30.0, ge=0.0, le=90.0, description="Highest camera pitch, degrees")


class AgentConfig(Section):
    radius_m: float = Field(0.18, gt=0.0, le=1.0, description="Agent body radius for collisions and the nav grid, metres")
    height_m: float = Field(
        1.2, gt=0.2, le=3.0,
        description="Clearance the agent needs, metres: anything lower blocks it (procedural houses: parts starting "
                    "below it; scans: a floor with less room above it)",
    )
    max_step_m: float = Field(0.2, ge=0.0, le=1.0, description="Highest step the agent climbs on a scan's floor, metres (habitat's recast: 0.2)")
    max_slope_deg: float = Field(45.0, gt=0.0, lt=90.0, description="Steepest floor the agent walks on a scan, degrees (habitat's recast: 45)")


class SceneConfig(Section):
    split: Literal["train", "val", "test"] = Field("train", description="Which house seed range to draw from")
    seed: int = Field(0, ge=0, description="House index inside the split (the house seed is derived from split+index)")
    min_rooms: int = Field(3, ge=3, le=9, description="Fewest rooms in a generated house")
    max_rooms: int = Field(9, ge=3, le=9, description="Most rooms in a generated house")
    wall_height_m: float = Field(2.5, ge=2.0, le=4.0, description="Wall and ceiling height, metres")
    door_width_m: float = Field(0.9, ge=0.6, le=2.0, description="Doorway width, metres")
    furniture_density: float = Field(1.0, ge=0.0, le=3.0, description="Multiplier on furniture count per room")
    misplace_prob: float = Field(0.05, ge=0.0, le=0.5, description="Chance an object lands in an unusual room (commonsense noise)")
    grid_cell_m: float = Field(0.05, ge=0.01, le=0.25, description="Navigation grid cell size, metres")
    source: Literal["procedural", "scans"] = Field(
        "procedural", description="Where scenes come from: 'procedural' houses from seeds, or 'scans' read from scene.scans"
    )
    scans: str | None = Field(
        None, description="Scans to load (scene.source=scans): a mesh file, a folder of them (HM3D, MP3D, Gibson, any "
                          "GLB/glTF/OBJ/PLY), or a habitat scene_dataset_config.json (docs/scans.md)",
    )
    scan_splits: dict[str, list[str] | str] = Field(
        default_factory=dict,
        description="Per split, a glob or a list of scan paths relative to scene.scans (default: the split's own "
                    "subfolder where there is one, else every scan in every split)",
    )
    up_axis: Literal["auto", "z", "y"] = Field(
        "auto", description="The scans' up axis: 'z' (habitat's HM3D/MP3D/Gibson files), 'y' (glTF's own convention), "
                            "or 'auto' (z for habitat layouts and OBJ/PLY, y for any other glTF)",
    )
    floor: int = Field(0, ge=0, description="Which floor of a multi-storey scan episodes use (0 = lowest)")
    category_map: str | None = Field(
        None, description="A TSV of '<object name> TAB <category>' lines that extends or overrides the shipped "
                          "scan category table (docs/scans.md)",
    )

    @model_validator(mode="after")
    def _check(self) -> "SceneConfig":
        if self.min_rooms > self.max_rooms:
            raise ValueError("scene.min_rooms must not exceed scene.max_rooms")
        if self.source == "scans" and not self.scans:
            raise ValueError("scene.source=scans needs scene.scans: give a scan file or folder with --set scene.scans=PATH")
        bad = set(self.scan_splits) - {"train", "val", "test"}
        if bad:
            raise ValueError(f"scene.scan_splits has unknown split(s) {', '.join(sorted(bad))}: use train, val, test")
        return self


class RenderConfig(Section):
    backend: Literal["auto", "tiny", "egl", "ray"] = Field(
        "auto", description="Renderer: 'tiny' (pybullet's CPU TinyRenderer), 'egl' (pybullet on a GPU, needs an EGL "
                            "driver), 'ray' (the Embree ray caster), or 'auto': tiny for procedural houses, ray for scans",
    )
    shadows: bool = Field(False, description="Render shadows (about 3x slower on the CPU renderer)")
    portal_culling: bool = Field(
        True, description="Draw only the rooms visible through doorways (same pixels, faster)"
    )
