"""Loaders for NBA SportVU player tracking (the paper's NBA data set).

Three public forms of the same kind of data are read (``nba/PROVENANCE.md`` documents each byte):

* :func:`load_nba_scenes_csv`: the paper's own 26 scenes, ``nba_full_split.csv`` (scene, player, x m, y m);
* :func:`load_sportvu_player_csvs`: the RL-Label authors' per-player dump of CLE @ GSW 2015-12-25, first quarter
  (``pos_data_<First Last>.csv``, feet);
* :func:`load_sportvu_json`: a raw SportVU game log (the JSON that neilmj/BasketballData ships as ``.7z``).

All positions become metres on the ground plane with the court centre near the origin, using the authors'
transform ``x = 0.3048 * x_ft - 14``, ``y = 0.3048 * y_ft - 7`` (it is what produced ``nba_full_split.csv``
exactly, so every NBA source lands in the same frame). Samples are 25 Hz (``dt`` = 0.04 s).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from rllabel.data._textio import parse_rows, read_text, require_file, split_header
from rllabel.data.trajectories import Trajectories
from rllabel.errors import DataError

DT = 0.04
"""Seconds between SportVU moments (25 Hz)."""

FEET_TO_M = 0.3048
COURT_OFFSET_M = (14.0, 7.0)
"""Subtracted after the feet-to-metre conversion, as the RL-Label authors did, to centre the 28.65 x 15.24 m court
roughly on the origin."""

GSW_PLAYERS = (
    "Andre Iguodala", "Andrew Bogut", "Brandon Rush", "Draymond Green", "Festus Ezeli", "Ian Clark",
    "James Michael McAdoo", "Klay Thompson", "Leandro Barbosa", "Marreese Speights", "Shaun Livingston",
    "Stephen Curry",
)
"""Golden State Warriors (home, team id 1610612744) roster of the 2015-12-25 game."""

CLE_PLAYERS = (
    "Iman Shumpert", "J.R. Smith", "James Jones", "Kevin Love", "Kyrie Irving", "LeBron James",
    "Matthew Dellavedova", "Mo Williams", "Timofey Mozgov", "Tristan Thompson",
)
"""Cleveland Cavaliers (visitor, team id 1610612739) roster of the 2015-12-25 game."""

TEAM_OF = {**{name: "GSW" for name in GSW_PLAYERS}, **{name: "CLE" for name in CLE_PLAYERS}}

PAPER_SCENE_LINEUPS = (
    (range(0, 20), ("Andrew Bogut", "Draymond Green", "Klay Thompson", "Stephen Curry", "Brandon Rush",
                    "Kevin Love", "LeBron James", "Timofey Mozgov", "Kyrie Irving", "J.R. Smith")),
    (range(20, 26), ("Andre Iguodala", "Draymond Green", "Festus Ezeli", "Iman Shumpert", "J.R. Smith",
                     "LeBron James", "Matthew Dellavedova", "Shaun Livingston", "Stephen Curry", "Tristan Thompson")),
)
"""``player_idx`` order of ``nba_full_split.csv``: who player 0..9 is, for scenes 0-19 and 20-25."""

PAPER_SCENE_POS_DATA_ROWS = (
    26, 422, 798, 1174, 1550, 1963, 2652, 3427, 3803, 4179, 4870, 5521, 5898, 6434, 6810, 7501, 7877, 8253,
    8629, 9005, 13331, 13707, 14083, 14459, 14847, 15408,
)
"""First row of each paper scene in ``pos_data_*.csv`` (verified exactly, see PROVENANCE.md)."""

PAPER_SCENE_SHAPE = (26, 10, 376)
"""(scenes, players, steps) of the authors' ``nba_full_split.csv``; a file of this shape gets player names."""


def feet_to_metres(x_ft: np.ndarray, y_ft: np.ndarray) -> np.ndarray:
    """SportVU court feet (origin at a corner) to centred metres, stacked on the last axis."""
    return np.stack([FEET_TO_M * np.asarray(x_ft) - COURT_OFFSET_M[0],
                     FEET_TO_M * np.asarray(y_ft) - COURT_OFFSET_M[1]], axis=-1)


def _whole(path: Path, values: np.ndarray, column: str) -> np.ndarray:
    if not np.allclose(values, np.round(values)) or (values < 0).any():
        bad = np.flatnonzero((values != np.round(values)) | (values < 0))[0]
        raise DataError(f"{path}: line {bad + 1}: {column} must be a whole number >= 0, got {values[bad]:g}")
    return np.round(values).astype(np.int64)


def paper_lineup(scene: int) -> tuple[str, ...]:
    """Names of players 0..9 in scene ``scene`` of the paper's ``nba_full_split.csv``."""
    for scenes, names in PAPER_SCENE_LINEUPS:
        if scene in scenes:
            return names
    raise DataError(f"the paper's NBA file has scenes 0-25, not {scene}")


def load_nba_scenes_csv(path: str | Path) -> list[Trajectories]:
    """Load scenes in the layout of the paper's ``nba_full_split.csv``.

    The file has no header and four columns ``scene_idx, player_idx, x_m, y_m``; rows are grouped by scene, then
    player, then time, one row per 0.04 s. There is no time column, so every player of a scene must have the same
    number of rows (a shorter block could not be placed in time; it usually means the file was cut short).

    When the file has the shape of the authors' file (26 scenes x 10 players x 376 steps) the players get their
    names and teams (GSW / CLE) from :data:`PAPER_SCENE_LINEUPS`, and ``meta["pos_data_start_row"]`` says where the
    scene starts in ``pos_data_*.csv``; otherwise ids are ``player_<idx>`` and names/teams are unknown.

    Returns:
        One :class:`Trajectories` per scene, in file order, every player present in every frame.

    Raises:
        DataError: Missing or empty file, malformed or truncated rows, non-numeric or non-finite values, non-integer
            scene/player indices, blocks that are not contiguous, or players with different row counts in a scene.
    """
    path = Path(path)
    table = parse_rows(path, read_text(path).splitlines(), ("scene_idx", "player_idx", "x_m", "y_m"))
    scene = _whole(path, table[:, 0], "scene_idx")
    player = _whole(path, table[:, 1], "player_idx")
    key = scene * (int(player.max()) + 1) + player
    cut = np.flatnonzero(np.diff(key) != 0) + 1
    starts = np.concatenate([[0], cut])
    stops = np.concatenate([cut, [len(table)]])
    blocks: dict[int, list[tuple[int, int, int]]] = {}
    order: list[int] = []
    for a, b in zip(starts, stops):
        s, p = int(scene[a]), int(player[a])
        if s not in blocks:
            blocks[s] = []
            order.append(s)
        elif order[-1] != s:
            raise DataError(f"{path}: line {a + 1}: rows of scene {s} are not contiguous")
        if any(q == p for q, _, _ in blocks[s]):
            raise DataError(f"{path}: line {a + 1}: rows of scene {s}, player {p} are not contiguous")
        blocks[s].append((p, a, b))
    for s in order:
        (p0, a0, b0), *rest = sorted(blocks[s])
        for p, a, b in rest:
            if b - a != b0 - a0:
                raise DataError(f"{path}: scene {s}: player {p} has {b - a} rows but player {p0} has {b0 - a0} "
                                "(every player needs one row per step; was the file cut short?)")
    steps = {v[0][2] - v[0][1] for v in blocks.values()}
    players_per_scene = {len(v) for v in blocks.values()}
    known = ((len(blocks), *players_per_scene, *steps) == PAPER_SCENE_SHAPE and order == list(range(len(order)))
             and all(sorted(p for p, _, _ in v) == list(range(PAPER_SCENE_SHAPE[1])) for v in blocks.values()))
    scenes: list[Trajectories] = []
    for s in order:
        players = sorted(blocks[s])
        positions = np.stack([table[a:b, 2:4] for _, a, b in players], axis=1)
        meta = {"file": str(path), "scene": s, "format": "nba_scenes_csv",
                "first_line": tuple(int(a) + 1 for _, a, _ in players)}  # so errors can name the file's line
        if known:
            names = tuple(paper_lineup(s)[p] for p, _, _ in players)
            ids, teams = names, tuple(TEAM_OF[n] for n in names)
            meta["pos_data_start_row"] = PAPER_SCENE_POS_DATA_ROWS[s]
        else:
            ids, names, teams = tuple(f"player_{p}" for p, _, _ in players), None, None
        scenes.append(Trajectories(
            positions=np.ascontiguousarray(positions), present=np.ones(positions.shape[:2], dtype=bool), dt=DT,
            ids=ids, names=names, teams=teams, source=f"{path}#scene{s}", meta=meta,
        ))
    return scenes


def _read_player_csv(path: Path) -> dict[str, np.ndarray]:
    """One ``pos_data_*.csv`` / ``clean_pos_data_*.csv`` file, columns found by header name."""
    header, lines = split_header(path, read_text(path))
    need = ("x_loc", "y_loc", "game_clock")
    missing = [c for c in need if c not in header]
    if missing:
        raise DataError(f"{path}: header {','.join(header)[:80]!r} lacks the column(s) {', '.join(missing)}")
    table = parse_rows(path, lines, header, first_line_no=2, optional=[c for c in header if c not in need])
    return {c: table[:, i] for i, c in enumerate(header)}


def load_sportvu_player_csvs(folder: str | Path, *, include_ball: bool = False,
                             prefix: str = "pos_data_") -> Trajectories:
    """Load a folder of per-player SportVU CSVs (``pos_data_<First Last>.csv``) as one long trajectory set.

    Row *i* is the same moment in every file. ``0,0`` means the player is off the court, so it becomes
    ``present = False``. Players never on the court are dropped (listed in ``meta["never_present"]``). The game
    clock is kept in ``meta["game_clock"]`` (and shot clock, quarter) because the rows only cover running-clock time
    and the scene maker must see where the clock jumps (stoppages) to avoid windows that span them.

    Args:
        folder: The folder holding the CSVs.
        include_ball: Also load ``<prefix>ball.csv`` as an object with id ``ball``. Off by default: the ball
            carries no label in the paper.
        prefix: File-name prefix; ``clean_pos_data_`` reads the authors' cleaned starter files instead (their
            different column order is handled by reading the header).

    Raises:
        DataError: Not a folder, no matching files, a malformed file (named), or files that disagree on the number
            of rows or on the game clock.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: no such folder" if not folder.exists() else f"{folder}: not a folder")
    files = sorted(p for p in folder.glob(f"{prefix}*.csv")
                   if p.is_file() and (include_ball or p.stem[len(prefix):] != "ball"))
    if not files:
        raise DataError(f"{folder}: no {prefix}*.csv files")
    return _player_files_to_trajectories(files, prefix=prefix, source=str(folder))


def _player_files_to_trajectories(files: list[Path], *, prefix: str, source: str) -> Trajectories:
    columns = [_read_player_csv(p) for p in files]
    ref = columns[0]
    for p, c in zip(files[1:], columns[1:]):
        if len(c["x_loc"]) != len(ref["x_loc"]):
            raise DataError(f"{p}: has {len(c['x_loc'])} rows but {files[0].name} has {len(ref['x_loc'])}; the "
                            "per-player files must cover the same moments")
        if not np.allclose(c["game_clock"], ref["game_clock"]):
            row = int(np.flatnonzero(~np.isclose(c["game_clock"], ref["game_clock"]))[0])
            raise DataError(f"{p}: line {row + 2}: game_clock differs from {files[0].name}; the per-player files "
                            "must cover the same moments")
    x = np.stack([c["x_loc"] for c in columns], axis=1)
    y = np.stack([c["y_loc"] for c in columns], axis=1)
    present = ~((x == 0) & (y == 0))
    positions = np.where(present[..., None], feet_to_metres(x, y), 0.0)
    names = [p.stem[len(prefix):] if p.stem.startswith(prefix) else p.stem for p in files]
    keep = present.any(axis=0)
    meta = {
        "folder": source, "format": "sportvu_player_csvs",
        "game_clock": ref["game_clock"].copy(),
        "shot_clock": ref.get("shot_clock", np.full(len(x), np.nan)).copy(),
        "quarter": ref.get("quarter", np.full(len(x), np.nan)).copy(),
        "never_present": tuple(n for n, k in zip(names, keep) if not k),
    }
    names = [n for n, k in zip(names, keep) if k]
    return Trajectories(
        positions=np.ascontiguousarray(positions[:, keep]), present=np.ascontiguousarray(present[:, keep]), dt=DT,
        ids=tuple(names), names=tuple(names), teams=tuple(TEAM_OF.get(n, "") for n in names),
        source=source, meta=meta,
    )


# ----------------------------------------------------------------------------------------------- raw SportVU JSON

MOMENT_GAP_FRAMES = 1
"""Consecutive moments more than this many 40 ms frames apart (by wall clock) start a new run."""


def _read_json_documents(path: Path) -> list[tuple[str, object]]:
    """The JSON documents in ``path``: the file itself, or every ``.json`` member of a ``.7z`` archive."""
    if path.suffix.lower() == ".7z":
        try:
            import py7zr
        except ImportError:  # pragma: no cover - py7zr is a dependency
            raise DataError(f"{path}: reading .7z archives needs the py7zr package (pip install py7zr)") from None
        try:
            with py7zr.SevenZipFile(path, mode="r") as archive:
                members = [n for n in archive.getnames() if n.lower().endswith(".json")]
                if not members:
                    raise DataError(f"{path}: the archive holds no .json file")
                with tempfile.TemporaryDirectory(prefix="rllabel-7z-") as tmp:
                    archive.extract(path=tmp, targets=members)
                    texts = [(m, (Path(tmp) / m).read_bytes()) for m in members]
        except DataError:
            raise
        except Exception as exc:  # py7zr raises several unrelated types for damaged archives
            raise DataError(f"{path}: not a readable 7z archive ({type(exc).__name__}: {exc})") from None
    else:
        texts = [(path.name, require_file(path).read_bytes())]
    docs = []
    for name, raw in texts:
        where = f"{path}" if name == path.name else f"{path} (member {name})"
        try:
            docs.append((where, json.loads(raw.decode("utf-8-sig"))))
        except UnicodeDecodeError:
            raise DataError(f"{where}: not UTF-8 text, so not a SportVU JSON log") from None
        except json.JSONDecodeError as exc:
            raise DataError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    return docs


def _roster(where: str, event: dict) -> dict[int, tuple[str, str]]:
    """player id -> (name, team abbreviation) from an event's ``visitor`` and ``home`` blocks."""
    out: dict[int, tuple[str, str]] = {}
    for side in ("visitor", "home"):
        team = event.get(side)
        if not isinstance(team, dict):
            continue
        abbr = str(team.get("abbreviation", ""))
        for p in team.get("players", []) or []:
            try:
                name = f"{p.get('firstname', '')} {p.get('lastname', '')}".strip()
                out[int(p["playerid"])] = (name or str(p["playerid"]), abbr)
            except (KeyError, TypeError, ValueError, AttributeError):
                raise DataError(f"{where}: event {event.get('eventId')!r}: malformed {side} player entry "
                                f"{p!r:.80}") from None
    return out


def _parse_moment(where: str, event_id, j: int, m) -> tuple[int, float, float, float, list]:
    bad = f"{where}: event {event_id!r}, moment {j}"
    if not isinstance(m, list) or len(m) < 6 or not isinstance(m[5], list):
        raise DataError(f"{bad}: expected [quarter, unix_ms, game_clock, shot_clock, null, [[team, player, x, y, z], "
                        f"...]], got {json.dumps(m)[:80]}")
    try:
        quarter, unix_ms = int(m[0]), float(m[1])
        game_clock = float(m[2]) if m[2] is not None else np.nan
        shot_clock = float(m[3]) if m[3] is not None else np.nan
        entries = [(int(e[0]), int(e[1]), float(e[2]), float(e[3])) for e in m[5]]
    except (TypeError, ValueError, IndexError):
        raise DataError(f"{bad}: non-numeric or missing field in {json.dumps(m)[:80]}") from None
    if not np.isfinite([unix_ms, *[v for e in entries for v in e[2:]]]).all():
        raise DataError(f"{bad}: non-finite (NaN or infinite) value")
    return quarter, unix_ms, game_clock, shot_clock, entries


def load_sportvu_json(path: str | Path, *, include_ball: bool = False) -> list[Trajectories]:
    """Load a raw SportVU game log (``.json``, or ``.7z`` holding it, as distributed by neilmj/BasketballData).

    Schema: ``{"gameid", "gamedate", "events": [{"eventId", "visitor": {..., "players": [...]}, "home": {...},
    "moments": [[quarter, unix_ms, game_clock, shot_clock, null, [[team_id, player_id, x_ft, y_ft, z_ft] x 11]]]}]}``
    with the ball first (team_id -1).

    Design: the events of a log overlap (consecutive events repeat the same moments), so one trajectory set per
    event would duplicate data and break the rule that scenes do not overlap. Instead all moments of all events are
    de-duplicated by (quarter, wall-clock time), sorted, and merged into *runs* of consecutive 25 Hz moments; a run
    ends at a quarter change or a gap of more than :data:`MOMENT_GAP_FRAMES` frame. Each run is one
    :class:`Trajectories`, whose objects are the players seen in it (present where they appear in a moment), named
    and assigned to teams from the events' rosters. ``meta`` keeps the game clock, shot clock, quarter and
    wall-clock time per frame, so that scene making can reject windows with stoppages.

    Args:
        path: A ``.json`` file or a ``.7z`` archive with one or more ``.json`` members.
        include_ball: Also return the ball (id ``ball``) as an object.

    Raises:
        DataError: Missing file, damaged archive, invalid JSON, a document that is not a SportVU log, malformed
            moments, or a log whose events carry no moments at all (some upstream archives are like that: they have
            events but no tracking data, hence no trajectories).
    """
    path = Path(path)
    require_file(path)
    runs: list[Trajectories] = []
    for where, doc in _read_json_documents(path):
        if not isinstance(doc, dict) or not isinstance(doc.get("events"), list):
            raise DataError(f"{where}: not a SportVU game log (expected an object with an 'events' list)")
        roster: dict[int, tuple[str, str]] = {}
        team_abbr: dict[int, str] = {}
        moments: dict[tuple[int, float], tuple[float, float, list, object]] = {}
        for event in doc["events"]:
            if not isinstance(event, dict):
                raise DataError(f"{where}: an event is not a JSON object: {json.dumps(event)[:80]}")
            roster.update(_roster(where, event))
            for side in ("visitor", "home"):
                if isinstance(event.get(side), dict) and "teamid" in event[side]:
                    team_abbr[int(event[side]["teamid"])] = str(event[side].get("abbreviation", ""))
            for j, m in enumerate(event.get("moments") or []):
                q, t, gc, sc, entries = _parse_moment(where, event.get("eventId"), j, m)
                moments.setdefault((q, t), (gc, sc, entries, event.get("eventId")))
        if not moments:
            raise DataError(f"{where}: the file has {len(doc['events'])} events but no moments (tracking data), "
                            "so it holds no trajectories")
        runs.extend(_moment_runs(where, doc, moments, roster, team_abbr, include_ball))
    return runs


def _moment_runs(where, doc, moments, roster, team_abbr, include_ball) -> list[Trajectories]:
    keys = sorted(moments)
    runs: list[list[tuple[int, float]]] = [[keys[0]]]
    for prev, key in zip(keys, keys[1:]):
        gap = round((key[1] - prev[1]) / (DT * 1000.0))
        if key[0] != prev[0] or gap > MOMENT_GAP_FRAMES:
            runs.append([key])
        elif gap >= 1:  # a moment less than half a frame after the previous one is a duplicate: skip it
            runs[-1].append(key)
    out = []
    for r, run in enumerate(runs):
        if len(run) < 2:
            continue
        objects: dict[int, int] = {}  # player id -> team id, in first-seen order
        for key in run:
            for team, pid, _, _ in moments[key][2]:
                if team == -1 and not include_ball:
                    continue
                objects.setdefault(-1 if team == -1 else pid, team)
        if not objects:
            continue
        order = sorted(objects, key=lambda pid: (objects[pid] == -1, objects[pid], pid))
        col = {pid: n for n, pid in enumerate(order)}
        positions = np.zeros((len(run), len(order), 2))
        present = np.zeros((len(run), len(order)), dtype=bool)
        for t, key in enumerate(run):
            for team, pid, x, y in moments[key][2]:
                n = col.get(-1 if team == -1 else pid)
                if n is not None and not present[t, n]:
                    positions[t, n] = feet_to_metres(x, y)
                    present[t, n] = True
        ids = tuple("ball" if pid == -1 else str(pid) for pid in order)
        names = tuple("ball" if pid == -1 else roster.get(pid, (str(pid), ""))[0] for pid in order)
        teams = tuple("" if pid == -1 else team_abbr.get(objects[pid], roster.get(pid, ("", ""))[1]) for pid in order)
        out.append(Trajectories(
            positions=positions, present=present, dt=DT, ids=ids, names=names, teams=teams,
            source=f"{where}#run{r}",
            meta={
                "file": where, "format": "sportvu_json", "gameid": doc.get("gameid"), "gamedate": doc.get("gamedate"),
                "quarter": np.array([k[0] for k in run]), "unix_ms": np.array([k[1] for k in run]),
                "game_clock": np.array([moments[k][0] for k in run]),
                "shot_clock": np.array([moments[k][1] for k in run]),
            },
        ))
    if not out:
        raise DataError(f"{where}: the moments form no run of two or more consecutive frames with players")
    return out
