"""``rllabel data download``: fetch exactly the public files rllabel reads, checked against a pinned manifest.

The manifest (``manifest.json`` beside this module) lists, per file, the data-folder path the loaders read,
the raw URL at a pinned commit of the public repository it comes from (the data's provenance), its size and
its sha256. Files go into a user data folder (default :func:`default_dir`, a per-user cache that
:func:`rllabel.data.paths.data_root` searches), so the loaders find them without any flag.

A transfer writes ``<file>.part`` next to its destination and resumes it with an HTTP range request when
run again; only a file whose size and sha256 match is renamed into place, so a loader never reads a partial
or corrupt file. ``--from DIR`` installs from a local copy (a data folder with the same layout, or any
folder holding files of the same names, such as a clone), for machines without network.
"""

from __future__ import annotations

import hashlib
import http.client
import json
import os
import shutil
import socket
import sys
import urllib.error
import urllib.request
from pathlib import Path

from rllabel.errors import DataError

MANIFEST = Path(__file__).with_name("manifest.json")
GROUPS = ("nba", "stu", "eth", "all")
CHUNK = 1 << 16


def manifest(group: str = "all") -> list[dict]:
    """The manifest's entries for ``group`` ('nba': NBA files and the authors' NBA policies; 'stu'; 'eth': the ETH
    crowd of the unseen suite; 'all')."""
    if group not in GROUPS:
        raise DataError(f"unknown data set {group!r}; expected one of {', '.join(GROUPS)}")
    files = json.loads(MANIFEST.read_text())["files"]
    return [f for f in files if group == "all" or f["dataset"] == group]


def default_dir() -> Path:
    """The per-user data folder: ``$XDG_CACHE_HOME/rllabel`` or ``~/.cache/rllabel``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "rllabel"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def _verified(path: Path, entry: dict) -> bool:
    return path.is_file() and path.stat().st_size == entry["size"] and sha256(path) == entry["sha256"]


def _bar(total: int, name: str):
    from tqdm import tqdm

    return tqdm(total=total, unit="B", unit_scale=True, desc=name, leave=False, disable=not sys.stderr.isatty())


def fetch(entry: dict, dest: Path, timeout: float = 30.0) -> None:
    """Download one manifest entry to ``dest`` (resuming ``dest.part``), then verify and move it into place."""
    part = dest.with_name(dest.name + ".part")
    dest.parent.mkdir(parents=True, exist_ok=True)
    have = part.stat().st_size if part.is_file() else 0
    if have > entry["size"]:
        part.unlink()
        have = 0
    if have < entry["size"]:
        req = urllib.request.Request(entry["url"], headers={"Range": f"bytes={have}-"} if have else {})
        try:
            with urllib.request.urlopen(req, timeout=timeout) as resp:
                if have and resp.status != 206:  # the server ignored the range: start over
                    have = 0
                mode = "ab" if have else "wb"
                with open(part, mode) as f, _bar(entry["size"], dest.name) as bar:
                    bar.update(have)
                    while True:
                        block = resp.read(CHUNK)
                        if not block:
                            break
                        f.write(block)
                        bar.update(len(block))
        except urllib.error.HTTPError as err:
            raise DataError(f"{entry['url']}: HTTP {err.code} {err.reason}; nothing was installed for {entry['path']}") from None
        except (urllib.error.URLError, socket.timeout, TimeoutError, ConnectionError, OSError,
                http.client.HTTPException) as err:
            reason = getattr(err, "reason", err)
            kept = part.stat().st_size if part.is_file() else 0
            where = (f"{kept:,} of {entry['size']:,} bytes kept in {part}, run the command again to resume" if kept
                     else f"nothing was installed for {entry['path']}")
            raise DataError(f"{entry['url']}: download failed ({reason}); {where}") from None
    _install(part, dest, entry, source=entry["url"])


def _install(part: Path, dest: Path, entry: dict, source: str) -> None:
    size = part.stat().st_size
    if size < entry["size"]:
        raise DataError(f"{source}: truncated ({size:,} of {entry['size']:,} bytes, kept in {part}); run the "
                        "command again to resume")
    digest = sha256(part)
    if size != entry["size"] or digest != entry["sha256"]:
        part.unlink()
        raise DataError(f"{source}: checksum mismatch for {entry['path']} (sha256 {digest[:12]}..., expected "
                        f"{entry['sha256'][:12]}...); the file was discarded")
    os.replace(part, dest)


def _find_local(entry: dict, source: Path) -> Path | None:
    """The entry's file in a local copy: at the same relative path, else any file of the same name and size."""
    same = source / entry["path"]
    if same.is_file():
        return same
    name = Path(entry["path"]).name
    # Splines match by size among all .vsp files: an OpenTraj clone names each one annotation.vsp.
    for p in source.rglob("*.vsp" if name.endswith(".vsp") else name):
        if p.is_file() and p.stat().st_size == entry["size"]:
            return p
    return None


def download(group: str = "all", target: str | Path | None = None, source: str | Path | None = None,
             timeout: float = 30.0, log=print) -> dict:
    """Install ``group``'s files into ``target`` (default :func:`default_dir`) from the network or ``source``.

    Returns ``{"dir", "installed", "present"}``. Files already installed and verified are left alone.
    """
    target = Path(target).expanduser() if target else default_dir()
    if target.exists() and not target.is_dir():
        raise DataError(f"--dir {target} is a file, not a folder")
    src = Path(source).expanduser() if source else None
    if src is not None and not src.is_dir():
        raise DataError(f"--from {source} is not a folder")
    installed, present = [], []
    for entry in manifest(group):
        dest = target / entry["path"]
        if _verified(dest, entry):
            present.append(entry["path"])
            continue
        if src is not None:
            found = _find_local(entry, src)
            if found is None:
                raise DataError(f"{entry['path']} is not in {src} (no file of that name and size)")
            dest.parent.mkdir(parents=True, exist_ok=True)
            part = dest.with_name(dest.name + ".part")
            shutil.copyfile(found, part)
            _install(part, dest, entry, source=str(found))
        else:
            fetch(entry, dest, timeout=timeout)
        installed.append(entry["path"])
        log(f"installed {entry['path']} ({entry['size']:,} bytes, sha256 verified)")
    return {"dir": str(target), "installed": installed, "present": present}
