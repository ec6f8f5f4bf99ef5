"""Indoor scenes like the paper's: a scene format, four scenario generators, composite
free-English instructions and their judge, on MiniGrid's engine.

This package is ground truth (like ``maconav.tasks``): agents never import it.
"""

from __future__ import annotations
