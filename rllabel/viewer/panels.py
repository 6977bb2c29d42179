"""The data tables the labels show: the NBA running box score when the public data is present, a generated
table otherwise (as in the paper's user study, where labels carried generated tables of numbers).

Each table is drawn once into an RGBA image that the viewer puts on the label's camera-facing panel.
"""

from __future__ import annotations

import csv
import json
import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np

PIXELS_PER_METRE = 240
"""Texture resolution of a panel (a 0.9 x 0.5 m panel is 216 x 120 pixels)."""
TEAM_COLOURS = {0: (29, 66, 138), 1: (134, 0, 56), None: (70, 70, 70)}
"""Home, away, unknown: the panel header and the player's box share this colour."""


def team_index(teams, k: int):
    """0 / 1 for the first / second distinct team of the scene, None when unknown."""
    if not teams or k < 0 or k >= len(teams) or not teams[k]:
        return None
    order = list(dict.fromkeys(t for t in teams if t))
    return order.index(teams[k]) if teams[k] in order[:2] else None


def _short_name(full: str) -> str:
    """'LeBron James' -> 'L. James', the box score's spelling."""
    parts = full.split()
    return f"{parts[0][0]}. {' '.join(parts[1:])}" if len(parts) > 1 else full


@lru_cache(maxsize=4)
def _box_records(path: str):
    with open(path) as f:
        return json.load(f)


@lru_cache(maxsize=4)
def _game_clock(ball_csv: str) -> tuple:
    with open(ball_csv) as f:
        return tuple(float(r["game_clock"]) if r.get("game_clock") else float("nan") for r in csv.DictReader(f))


def nba_box_score(data_root: Path | None, name: str, start_row: int | None) -> dict | None:
    """The player's first-quarter box score at the scene's start, from ``boxPerRecord.json``.

    The scene's game clock comes from the SportVU ball track at ``start_row`` (the paper's scenes record
    where they start in the quarter's tracks); without it the quarter's last record is used.
    """
    if data_root is None:
        return None
    box = Path(data_root) / "nba" / "rl_label_processed" / "boxPerRecord.json"
    if not box.is_file():
        return None
    try:
        records = [r for r in _box_records(str(box)) if r.get("Quarter") == 1]
    except (OSError, ValueError):
        return None
    clock = None
    ball = Path(data_root) / "nba" / "cle_at_gsw_2015-12-25_q1" / "pos_data_ball.csv"
    if start_row is not None and ball.is_file():
        try:
            clocks = _game_clock(str(ball))
            clock = clocks[min(int(start_row), len(clocks) - 1)]
        except (OSError, ValueError, KeyError):
            clock = None
    chosen = None
    for r in records:  # records run forward in time (SecLeft decreasing)
        if clock is None or r["SecLeft"] >= clock:
            chosen = r
    if chosen is None and not records:
        return None
    short = _short_name(name)
    for p in (chosen or records[0])["players"]:
        if p.get("name") == short:
            if chosen is None:  # before the quarter's first scoring record: nothing recorded yet
                return {k: (0 if isinstance(v, int) else "0 - 0" if " - " in str(v) else v) for k, v in p.items()}
            return p
    return None


def table_rows(name: str, box: dict | None) -> tuple[str, list[tuple[str, str]]]:
    """Header and (key, value) rows of a label's table."""
    if box is not None:
        return f"{name}  {box.get('role', '')}", [
            ("PTS", str(box.get("PTS", 0))), ("REB", str(box.get("REB", 0))), ("AST", str(box.get("AST", 0))),
            ("FG", str(box.get("FG", "0 - 0"))), ("3PT", str(box.get("3PT", "0 - 0"))), ("PF", str(box.get("PF", 0))),
        ]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    return f"#{name}", [("A", f"{rng.integers(0, 100)}"), ("B", f"{rng.integers(0, 100)}"),
                        ("C", f"{rng.uniform(0, 10):.1f}"), ("D", f"{rng.integers(0, 100)}"),
                        ("E", f"{rng.integers(0, 100)}"), ("F", f"{rng.uniform(0, 10):.1f}")]


def table_image(header: str, rows, width_m: float, height_m: float, colour=(70, 70, 70)) -> np.ndarray:
    """An RGB image [H, W, 3] of the table, sized to the panel."""
    from PIL import Image, ImageDraw, ImageFont

    w, h = int(round(width_m * PIXELS_PER_METRE)), int(round(height_m * PIXELS_PER_METRE))
    img = Image.new("RGB", (w, h), (250, 250, 247))
    draw = ImageDraw.Draw(img)
    head_h = max(h // 4, 12)
    draw.rectangle([0, 0, w, head_h], fill=tuple(colour))
    try:
        font = ImageFont.load_default(size=max(head_h - 8, 9))
        small = ImageFont.load_default(size=max(h // 7, 9))
    except TypeError:  # older Pillow without sized default fonts
        font = small = ImageFont.load_default()
    draw.text((6, 3), header[:28], fill=(255, 255, 255), font=font)
    cols = 3
    cell_w, cell_h = w / cols, (h - head_h) / 2
    for i, (key, value) in enumerate(rows[: 2 * cols]):
        x, y = (i % cols) * cell_w + 5, head_h + (i // cols) * cell_h + 4
        draw.text((x, y), key, fill=(110, 110, 110), font=small)
        draw.text((x, y + cell_h * 0.42), value, fill=(20, 20, 20), font=small)
    draw.rectangle([0, 0, w - 1, h - 1], outline=(40, 40, 40), width=2)
    return np.asarray(img)
