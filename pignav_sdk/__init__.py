"""pignav-sdk: PIG-Nav image-goal navigation as a Python SDK.

    from pignav_sdk import Policy
    policy = Policy.from_pretrained("pignav-sim-apt0")
    out = policy.step(obs_rgb, goal_rgb)     # metres and radians, robot frame
"""

from .checkpoint import list_bundled as list_pretrained
from .config import PigNavConfig, PreprocessConfig
from .control import CommandWatchdog, VelocityCommand, WaypointController
from .errors import (
    CheckpointError,
    CheckpointFormatError,
    CheckpointIntegrityError,
    CheckpointNotFoundError,
    ConfigError,
    InvalidInputError,
    PigNavError,
    StateDictMismatchError,
    TopoMapError,
)
from .guard import Guard, GuardConfig, GuardState, RangeScan
from .modeling import PigNavModel
from .navigator import NavigatorConfig, NavStepOutput, PlanState, TopoNavigator
from .policy import Policy, StepOutput
from .preprocess import PreparedImages
from .topomap import Edge, Node, TopoMap, TopoMapBuildConfig
from .vit_import import ImportReport, load_vit_weights

__version__ = "0.1.0"

__all__ = [
    "Policy",
    "StepOutput",
    "PreparedImages",
    "PigNavConfig",
    "PreprocessConfig",
    "PigNavModel",
    "WaypointController",
    "CommandWatchdog",
    "VelocityCommand",
    "load_vit_weights",
    "ImportReport",
    "list_pretrained",
    "PigNavError",
    "ConfigError",
    "InvalidInputError",
    "CheckpointError",
    "CheckpointNotFoundError",
    "CheckpointFormatError",
    "CheckpointIntegrityError",
    "StateDictMismatchError",
    "TopoMap",
    "TopoMapBuildConfig",
    "Node",
    "Edge",
    "TopoMapError",
    "TopoNavigator",
    "NavigatorConfig",
    "NavStepOutput",
    "PlanState",
    "Guard",
    "GuardConfig",
    "GuardState",
    "RangeScan",
]
