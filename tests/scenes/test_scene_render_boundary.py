"""Pictures of scenes, and the honesty boundary: agents never import the scenes package."""

from __future__ import annotations

import ast
from pathlib import Path

from maconav.scenes.generators import generate_episode
from maconav.scenes.render import render_episode, save_episode_png

SRC = Path(__file__).resolve().parents[2] / "src" / "maconav"


def test_render_marks_key_points(tmp_path) -> None:
    episode = generate_episode("office", 2)
    plain = render_episode(episode, tile=12, caption=False)
    assert plain.size == (episode.scene.width * 12, episode.scene.height * 12)
    captioned = render_episode(episode, tile=12)
    assert captioned.height > plain.height
    path = save_episode_png(episode, tmp_path / "img" / "scene.png", tile=12)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_agents_never_import_scenes() -> None:
    guarded = [*sorted((SRC / "agents").rglob("*.py")), SRC / "master.py", SRC / "map.py"]
    for path in guarded:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n == "maconav.scenes" or n.startswith("maconav.scenes.")
                           for n in names), path
