"""Conformance checks for the extension points, in the spirit of gymnasium's ``check_env``.

>>> from maconav.testing import check_robot
>>> from maconav.tasks.suites import get_suite
>>> with get_suite("chain-3").make_robot(0) as robot:
...     report = check_robot(robot)
"""

from maconav.robots.checker import CheckReport, RobotCheckError, check_robot

__all__ = ["CheckReport", "RobotCheckError", "check_robot"]
