"""Top-down pictures of scene episodes: the MiniGrid rendering with rooms tinted, the
start marked, every key point outlined and numbered, and the instruction underneath.

>>> from maconav.scenes.generators import generate_episode
>>> image = render_episode(generate_episode("gym", 1), tile=16)
>>> image.mode, image.width >= 16 * 28
('RGB', True)
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from maconav.scenes.episode import Episode
from maconav.scenes.load import SceneEnv

#: Floor tints per room type (the floor is black in MiniGrid).
TINTS: dict[str, tuple[int, int, int]] = {
    "corridor": (52, 52, 60), "hallway": (52, 52, 60), "reception": (55, 50, 62),
    "lobby": (55, 50, 62), "office": (40, 52, 70), "meeting room": (60, 45, 70),
    "print room": (45, 62, 62), "laboratory": (36, 64, 60), "storage room": (62, 56, 40),
    "living room": (70, 52, 40), "kitchen": (66, 62, 38), "bedroom": (48, 42, 72),
    "bathroom": (38, 60, 72), "dining room": (70, 48, 48), "gym": (60, 40, 40),
    "locker room": (40, 58, 44), "other": (50, 50, 50),
}
DOORWAY = (85, 85, 90)
MARK = (255, 215, 0)
REGION = (255, 120, 200)


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # pragma: no cover - Pillow < 10.1
        return ImageFont.load_default()


def render_episode(episode: Episode, tile: int = 24, caption: bool = True) -> Image.Image:
    """The episode's scene from above, key points numbered in instruction order."""
    env = SceneEnv(episode)
    env.reset(seed=episode.seed or 0)
    frame = env.grid.render(tile, agent_pos=(int(env.agent_pos[0]), int(env.agent_pos[1])),
                            agent_dir=env.agent_dir)
    scene, m = episode.scene, env.scene_map
    assert m is not None
    types = {r.name: r.type for r in scene.rooms}
    frame = frame.copy()
    tints = {c: TINTS.get(types[room], TINTS["other"]) for c, room in m.room_at.items()}
    tints.update({c: DOORWAY for d in m.doorways for c in d.cells})
    for (x, y), tint in tints.items():
        if (x, y) in m.object_at:
            continue
        block = frame[y * tile:(y + 1) * tile, x * tile:(x + 1) * tile]
        empty = block.sum(axis=2) < 30  # floor, not the agent or a door
        block[empty] = tint
    image = Image.fromarray(frame.astype(np.uint8))
    overlay = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    font = _font(max(10, tile * 2 // 3))
    for number, kp in enumerate(episode.key_points, start=1):
        cells = kp.cells
        if kp.kind == "region":
            for x, y in cells:
                draw.rectangle([x * tile + 2, y * tile + 2, (x + 1) * tile - 3,
                                (y + 1) * tile - 3], outline=REGION + (255,),
                               fill=REGION + (60,), width=2)
        else:
            xs, ys = [c[0] for c in cells], [c[1] for c in cells]
            draw.rectangle([min(xs) * tile, min(ys) * tile, (max(xs) + 1) * tile - 1,
                            (max(ys) + 1) * tile - 1], outline=MARK + (255,),
                           width=max(2, tile // 8))
        x, y = min(cells, key=lambda c: (c[1], c[0]))
        cx, cy = x * tile + tile // 2, y * tile + tile // 2
        r = tile // 2 - 1
        colour = REGION if kp.kind == "region" else MARK
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour + (235,),
                     outline=(0, 0, 0, 255))
        draw.text((cx, cy), str(number), fill=(0, 0, 0, 255), font=font, anchor="mm")
    image = Image.alpha_composite(image.convert("RGBA"), overlay).convert("RGB")
    if not caption:
        return image
    size = max(10, tile * 2 // 3)
    width = max(image.width, 44 * size)  # room for the legend under narrow scenes
    lines = textwrap.wrap(episode.instruction, width=int(width / (size * 0.55)))
    lines.append("")
    lines += [f"{i}. {'[region] ' if k.kind == 'region' else ''}{k.phrase}  ({k.ref})"
              for i, k in enumerate(episode.key_points, start=1)]
    line_h = size + 4
    out = Image.new("RGB", (width, image.height + line_h * len(lines) + 12),
                    (250, 250, 250))
    out.paste(image, (0, 0))
    text = ImageDraw.Draw(out)
    for i, line in enumerate(lines):
        text.text((8, image.height + 6 + i * line_h), line, fill=(20, 20, 20), font=font)
    return out


def save_episode_png(episode: Episode, path: str | Path, tile: int = 24) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    render_episode(episode, tile=tile).save(path)
    return path
