"""Fixtures for the data tests: the real files (skipped only when no data folder exists) and small hand-written
files in the documented formats, written into pytest's tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import require_real_data
from sportvu_fixture import sportvu_log


@pytest.fixture(scope="session")
def root() -> Path:
    """The public data folder; tests that need real files are skipped only when there is none."""
    return require_real_data()


@pytest.fixture(scope="session")
def nba_csv(root) -> Path:
    return root / "nba" / "rl_label_processed" / "nba_full_split.csv"


@pytest.fixture(scope="session")
def pos_data_dir(root) -> Path:
    return root / "nba" / "cle_at_gsw_2015-12-25_q1"


@pytest.fixture(scope="session")
def raw_7z(root) -> Path:
    return root / "nba" / "sportvu_raw_format_sample" / "01.23.2016.CHI.at.CLE.7z"


@pytest.fixture(scope="session")
def ucy(root) -> Path:
    return root / "ucy"


@pytest.fixture
def sportvu_json(tmp_path) -> Path:
    path = tmp_path / "0000000001.json"
    path.write_text(json.dumps(sportvu_log()))
    return path


@pytest.fixture
def sportvu_7z(tmp_path, sportvu_json) -> Path:
    import py7zr

    path = tmp_path / "01.01.2016.VIS.at.HOM.7z"
    with py7zr.SevenZipFile(path, "w") as archive:
        archive.write(sportvu_json, arcname=sportvu_json.name)
    return path


@pytest.fixture
def write(tmp_path):
    """write(name, text) -> Path: a file with exactly this text in tmp_path (no newline translation)."""

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(text.encode())
        return path

    return _write
