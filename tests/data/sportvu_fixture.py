"""A hand-written raw SportVU game log in the schema of nba/PROVENANCE.md, for testing moment parsing (the real
sample archive has no moments)."""

from __future__ import annotations

import numpy as np


def sportvu_log(num_moments: int = 400, *, gap_after: int | None = None, overlap: int = 50) -> dict:
    """A small raw SportVU game log in the documented schema.

    Two events whose moments overlap by ``overlap`` moments (as real logs do), 10 players and the ball, positions in
    feet moving smoothly, game clock running at 0.04 s per moment from 720. ``gap_after`` drops 5 moments after that
    index (a hole in the wall-clock time), which must split the data into two runs.
    """
    visitor = {"name": "Visitors", "teamid": 1, "abbreviation": "VIS",
               "players": [{"lastname": f"V{k}", "firstname": "Vis", "playerid": 100 + k, "jersey": str(k),
                            "position": "G"} for k in range(5)]}
    home = {"name": "Home", "teamid": 2, "abbreviation": "HOM",
            "players": [{"lastname": f"H{k}", "firstname": "Hom", "playerid": 200 + k, "jersey": str(k),
                         "position": "F"} for k in range(5)]}
    moments = []
    for i in range(num_moments):
        if gap_after is not None and gap_after < i <= gap_after + 5:
            continue
        t = i * 0.04
        entries = [[-1, -1, 47.0 + 10 * np.sin(t), 25.0, 5.0]]
        for k in range(5):
            entries.append([1, 100 + k, 20.0 + 4 * k + t, 10.0 + 5 * k, 0.0])
            entries.append([2, 200 + k, 70.0 - 4 * k - t, 12.0 + 5 * k, 0.0])
        moments.append([1, 1450000000000 + 40 * i, round(720.0 - t, 2), 24.0, None, entries])
    half = len(moments) // 2
    events = [
        {"eventId": "1", "visitor": visitor, "home": home, "moments": moments[: half + overlap]},
        {"eventId": "2", "visitor": visitor, "home": home, "moments": moments[half - overlap :]},
        {"eventId": "3", "visitor": visitor, "home": home, "moments": []},
    ]
    return {"gameid": "0000000001", "gamedate": "2016-01-01", "events": events}
