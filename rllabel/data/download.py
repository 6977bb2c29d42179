"""``rllabel data download``: fetch exactly the public files rllabel reads, checked against a pinned manifest.

The manifest (``manifest.json`` beside this module) lists, per file, the data-folder path the loaders read,
the raw URL at a pinned commit of the public repository it comes from (the data's provenance), its size and
its sha256. Files go into a user data folder (default :func:`default_dir`, a per-user cache that
:func:`rllabel.data.paths.data_root` searches), so the loaders find them without any flag.

A transfer writes ``<file>.part`` next to its destination and resumes it with an HTTP range request when
run again; only a file whose size and sha256 match is renamed into place, so a loader never reads a partial
or corrupt file. ``--from DIR`` installs from a local copy (a data folder with the same layout, a clone of
the repository a file comes from, or a folder holding the files by name), for machines without network; it
looks only where those layouts put each file, in DIR and its immediate subfolders, so a wrong DIR (even ``/``)
is refused at once instead of being walked.
"""

from __future__ import annotations

import hashlib
import http.client
import json
import os
import shutil
import socket
import stat
import sys
import urllib.error
import urllib.parse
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


SUBFOLDER_LIMIT = 200
"""How many immediate subfolders of ``--from`` are looked into (a folder of clones has a handful)."""


def _upstream_path(entry: dict) -> str | None:
    """The file's path inside its public repository, from the manifest's raw URL (owner/repo/commit/PATH)."""
    url = urllib.parse.urlsplit(entry.get("url", ""))
    parts = url.path.strip("/").split("/")
    if url.netloc != "raw.githubusercontent.com" or len(parts) < 4:
        return None
    return urllib.parse.unquote("/".join(parts[3:]))


def _roots(source: Path) -> list[Path]:
    """``source`` and its immediate subfolders (a folder holding several clones or data folders), bounded."""
    roots = [source]
    try:
        with os.scandir(source) as it:
            for d in it:
                if len(roots) > SUBFOLDER_LIMIT:
                    break
                try:
                    if d.is_dir() and not d.name.startswith("."):
                        roots.append(Path(d.path))
                except OSError:
                    continue
    except OSError as err:
        raise DataError(f"--from {source} cannot be read ({err.strerror or err})") from None
    return roots


def _find_local(entry: dict, roots: list[Path]) -> Path | None:
    """The entry's file in a local copy, looked for only where it can be (never a walk of the whole tree).

    In each root (the ``--from`` folder and its immediate subfolders): the data-folder layout
    (``nba/...``, ``ucy/...``), the upstream repository's own layout (a clone of RL-Label or OpenTraj), and the
    bare file name (a flat folder of downloads); a spline file also matches any ``.vsp`` of the same size in
    those folders, as an OpenTraj clone names each one annotation.vsp.
    """
    rel = [entry["path"], _upstream_path(entry), Path(entry["path"]).name]
    for root in roots:
        for r in filter(None, rel):
            size = _size(root / r)
            if size is not None and (r == entry["path"] or size == entry["size"]):
                return root / r
    if entry["path"].endswith(".vsp"):
        folders = [root / d for root in roots for d in (Path(entry["path"]).parent, Path(rel[1] or ".").parent, ".")]
        for folder in dict.fromkeys(folders):
            try:
                names = sorted(n for n in os.listdir(folder) if n.lower().endswith(".vsp"))
            except OSError:  # not there, not a folder, or not readable: nothing to find in it
                continue
            for n in names:
                if _size(folder / n) == entry["size"]:
                    return folder / n
    return None


def _size(path: Path) -> int | None:
    """The size of a regular file, None for anything else (missing, a folder, unreadable)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_size if stat.S_ISREG(st.st_mode) else None


def _locate_all(entries: list[dict], source: Path) -> dict:
    """Each entry's local file; a folder that holds none or only some of them is refused at once, in one line."""
    roots = _roots(source)
    found = {e["path"]: _find_local(e, roots) for e in entries}
    if not any(found.values()):
        raise DataError(f"--from {source} holds none of the {len(entries)} files to install: give a data folder "
                        f"(with {entries[0]['path'].split('/')[0]}/...), a clone of the files' repository or a "
                        "folder of the downloaded files (looked in it and its immediate subfolders)")
    missing = [path for path, f in found.items() if f is None]
    if missing:  # refused before anything is copied, so a half-matching folder installs nothing
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise DataError(f"{missing[0]}{more} is not in {source} (no file of that name and size); nothing was "
                        "installed")
    return found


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
    installed, present, todo = [], [], []
    for entry in manifest(group):
        (present if _verified(target / entry["path"], entry) else todo).append(entry)
    present = [e["path"] for e in present]
    local = _locate_all(todo, src) if src is not None and todo else {}
    for entry in todo:
        dest = target / entry["path"]
        if src is not None:
            found = local[entry["path"]]
            dest.parent.mkdir(parents=True, exist_ok=True)
            part = dest.with_name(dest.name + ".part")
            shutil.copyfile(found, part)
            _install(part, dest, entry, source=str(found))
        else:
            fetch(entry, dest, timeout=timeout)
        installed.append(entry["path"])
        log(f"installed {entry['path']} ({entry['size']:,} bytes, sha256 verified)")
    return {"dir": str(target), "installed": installed, "present": present}
