"""Conformance checks for the extension points, in the spirit of gymnasium's ``check_env``.

``check_robot`` drives a robot through the Robot contract (it is composed of smaller
checks, each importable from :mod:`maconav.robots.checker`); ``check_agents`` checks
agents against their roles' protocols, as the Master and ``--agents`` do before the
first step.

>>> from maconav.testing import check_agents, check_robot
>>> from maconav.tasks.suites import get_suite
>>> with get_suite("chain-3").make_robot(0) as robot:
...     report = check_robot(robot)
>>> from maconav.agents import RuleBasedPlanner
>>> check_agents({"planner": RuleBasedPlanner()})
"""

from maconav.agents.conformance import AgentCheckError, check_agent, check_agents
from maconav.robots.checker import CheckReport, RobotCheckError, check_robot

__all__ = ["AgentCheckError", "CheckReport", "RobotCheckError", "check_agent", "check_agents",
           "check_robot"]
