"""maconav: MA-CoNav, a Master agent driving planning, observation, execution and memory
agents through an explicit state machine, for long multi-target navigation instructions.

>>> import maconav
>>> maconav.Action.STOP.value
'Stop'
"""

from maconav.master import Master, MasterConfig, Phase
from maconav.types import Action, Plan, Pose, SceneDescription, Subtask

__version__ = "0.1.0"

__all__ = ["Action", "Master", "MasterConfig", "Phase", "Plan", "Pose", "SceneDescription",
           "Subtask", "__version__"]
