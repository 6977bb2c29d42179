"""``rllabel data download`` against a fixture mirror on 127.0.0.1 (never the internet): success, resume after an
interrupted transfer, checksum mismatch, HTTP 404, a server that stalls, and ``--from`` a local copy."""

from __future__ import annotations

import hashlib
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from rllabel.data import download as dl
from rllabel.errors import DataError

PAYLOAD = bytes(range(256)) * 1000  # 256 kB


class Mirror:
    """Serves ``files`` by URL path; ``mode``: 'ok', 'cut' (the first response stops half-way), 'stall', 'corrupt'."""

    def __init__(self, files):
        self.files, self.mode, self.requests = files, "ok", []
        mirror = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def do_GET(self):
                mirror.requests.append((self.path, self.headers.get("Range")))
                body = mirror.files.get(self.path)
                if body is None:
                    self.send_error(404, "Not Found")
                    return
                if mirror.mode == "corrupt":
                    body = body[:-1] + b"?"
                start = int(self.headers["Range"].split("=")[1].split("-")[0]) if self.headers.get("Range") else 0
                self.send_response(206 if start else 200)
                self.send_header("Content-Length", str(len(body) - start))
                self.end_headers()
                if mirror.mode == "stall":
                    time.sleep(3)
                    return
                if mirror.mode == "cut":
                    mirror.mode = "ok"
                    self.wfile.write(body[start:start + len(body) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    return
                self.wfile.write(body[start:])

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self):
        self.server.shutdown()


@pytest.fixture
def mirror(monkeypatch):
    m = Mirror({"/a/scene.csv": PAYLOAD, "/b/model.onnx": PAYLOAD[::-1]})
    entries = [{"dataset": "nba", "path": "nba/scene.csv", "url": m.url + "/a/scene.csv", "size": len(PAYLOAD),
                "sha256": hashlib.sha256(PAYLOAD).hexdigest()},
               {"dataset": "nba", "path": "authors_models/model.onnx", "url": m.url + "/b/model.onnx",
                "size": len(PAYLOAD), "sha256": hashlib.sha256(PAYLOAD[::-1]).hexdigest()}]
    monkeypatch.setattr(dl, "manifest", lambda group="all": entries)
    yield m, entries
    m.close()


def test_download_installs_verified_files(mirror, tmp_path):
    res = dl.download("nba", tmp_path, log=lambda s: None)
    assert sorted(res["installed"]) == ["authors_models/model.onnx", "nba/scene.csv"]
    assert (tmp_path / "nba" / "scene.csv").read_bytes() == PAYLOAD
    again = dl.download("nba", tmp_path, log=lambda s: None)
    assert again["installed"] == [] and len(again["present"]) == 2


def test_an_interrupted_transfer_resumes(mirror, tmp_path):
    m, _ = mirror
    m.mode = "cut"
    with pytest.raises(DataError, match="run the command again to resume"):
        dl.download("nba", tmp_path, log=lambda s: None)
    assert not (tmp_path / "nba" / "scene.csv").exists()  # the loader never sees a partial file
    part = tmp_path / "nba" / "scene.csv.part"
    assert 0 < part.stat().st_size < len(PAYLOAD)
    dl.download("nba", tmp_path, log=lambda s: None)
    assert (tmp_path / "nba" / "scene.csv").read_bytes() == PAYLOAD and not part.exists()
    assert any(r and r.startswith("bytes=") and r != "bytes=0-" for _, r in m.requests)  # a range request


def test_checksum_mismatch_discards_the_file(mirror, tmp_path):
    mirror[0].mode = "corrupt"
    with pytest.raises(DataError, match="checksum mismatch"):
        dl.download("nba", tmp_path, log=lambda s: None)
    assert not list((tmp_path / "nba").glob("scene.csv*"))


def test_http_404_is_one_clear_error(mirror, tmp_path):
    _, entries = mirror
    entries[0]["url"] = mirror[0].url + "/missing.csv"
    with pytest.raises(DataError, match="HTTP 404"):
        dl.download("nba", tmp_path, log=lambda s: None)
    assert not (tmp_path / "nba" / "scene.csv").exists()


def test_a_stalled_server_times_out(mirror, tmp_path):
    mirror[0].mode = "stall"
    t0 = time.time()
    with pytest.raises(DataError, match="download failed"):
        dl.download("nba", tmp_path, timeout=0.5, log=lambda s: None)
    assert time.time() - t0 < 10 and not (tmp_path / "nba" / "scene.csv").exists()


def test_install_from_a_local_copy_and_find_it(mirror, tmp_path, monkeypatch):
    copy = tmp_path / "clone" / "deep"
    copy.mkdir(parents=True)
    (copy / "scene.csv").write_bytes(PAYLOAD)
    (copy / "model.onnx").write_bytes(PAYLOAD[::-1])
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    res = dl.download("nba", None, tmp_path / "clone", log=lambda s: None)
    assert res["dir"] == str(tmp_path / "cache" / "rllabel") and len(res["installed"]) == 2
    (copy / "scene.csv").write_bytes(PAYLOAD[:-1] + b"!")  # same name and size, wrong content
    (tmp_path / "cache" / "rllabel" / "nba" / "scene.csv").unlink()
    with pytest.raises(DataError, match="checksum mismatch"):
        dl.download("nba", None, tmp_path / "clone", log=lambda s: None)


def test_the_loaders_find_the_per_user_folder(tmp_path, monkeypatch):
    from rllabel.data import paths

    monkeypatch.delenv("RLLABEL_DATA", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(paths, "_package_repo", lambda: tmp_path / "nowhere" / "repo")
    monkeypatch.chdir(tmp_path)
    assert paths.data_root() is None
    (tmp_path / "rllabel" / "nba").mkdir(parents=True)
    assert paths.data_root() == tmp_path / "rllabel"
    assert "rllabel data download" in paths.data_source()


def test_the_real_manifest_matches_the_data_folder():
    from tests.conftest import require_real_data

    root = require_real_data()
    entries = dl.manifest("all")
    assert {e["dataset"] for e in entries} == {"nba", "stu", "eth"}
    assert len(entries) == 16 + 22 + 1  # + the quarter's player files + the ETH crowd (the unseen suite)
    for e in entries:
        p = root / e["path"]
        assert p.is_file() and p.stat().st_size == e["size"] and dl.sha256(p) == e["sha256"], e["path"]


def test_from_the_file_system_root_is_refused_within_a_second(tmp_path, capsys):
    """``--from /`` used to walk the whole file system (still running after a minute); it looks only where
    the manifest's files can be and says so in one line."""
    t0 = time.perf_counter()
    with pytest.raises(DataError, match=r"^--from / holds none of the \d+ files to install"):
        dl.download("all", tmp_path / "dest", "/", log=lambda s: None)
    assert time.perf_counter() - t0 < 1.0
    from rllabel.cli import main

    assert main(["data", "download", "--from", "/", "--dir", str(tmp_path / "dest")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rllabel: error: --from / holds none"), err
    assert not (tmp_path / "dest").exists()


def test_a_huge_tree_without_manifest_files_at_its_top_is_refused_quickly(mirror, tmp_path):
    """A file buried deep in a big tree is not looked for: the refusal costs a few look-ups, not a walk."""
    big = tmp_path / "big"
    for i in range(60):
        deep = big.joinpath(f"d{i}", *[f"level{k}" for k in range(6)])
        deep.mkdir(parents=True)
        for j in range(20):
            (deep / f"f{j}.txt").write_text("x")
    (big / "d7" / "level0" / "level1" / "scene.csv").write_bytes(PAYLOAD)
    t0 = time.perf_counter()
    with pytest.raises(DataError, match=r"holds none of the 2 files"):
        dl.download("nba", tmp_path / "dest", big, log=lambda s: None)
    assert time.perf_counter() - t0 < 1.0 and not (tmp_path / "dest").exists()


def test_from_finds_data_folder_clone_and_flat_layouts_and_refuses_a_partial_one(monkeypatch, tmp_path):
    """The layouts ``--from`` reads: the data folder's, the upstream repository's (from the manifest URL,
    also one folder down, as in a folder of clones) and a flat folder of the files."""
    raw = "https://raw.githubusercontent.com/owner/repo/0123abc"
    entries = [{"dataset": "nba", "path": "nba/scene.csv", "url": raw + "/Assets/Stream%20ing/scene.csv",
                "size": len(PAYLOAD), "sha256": hashlib.sha256(PAYLOAD).hexdigest()},
               {"dataset": "nba", "path": "ucy/original_vsp/a.vsp", "url": raw + "/datasets/UCY/a/annotation.vsp",
                "size": len(PAYLOAD) - 1, "sha256": hashlib.sha256(PAYLOAD[1:]).hexdigest()}]
    monkeypatch.setattr(dl, "manifest", lambda group="all": entries)
    layouts = {"data": {"nba/scene.csv": PAYLOAD, "ucy/original_vsp/a.vsp": PAYLOAD[1:]},
               "clones": {"repo/Assets/Stream ing/scene.csv": PAYLOAD, "OpenTraj/datasets/UCY/a/annotation.vsp":
                          PAYLOAD[1:]},
               "flat": {"scene.csv": PAYLOAD, "renamed.vsp": PAYLOAD[1:]}}
    for name, files in layouts.items():
        for rel, body in files.items():
            (tmp_path / name / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / name / rel).write_bytes(body)
        res = dl.download("nba", tmp_path / f"dest-{name}", tmp_path / name, log=lambda s: None)
        assert sorted(res["installed"]) == ["nba/scene.csv", "ucy/original_vsp/a.vsp"], name
    (tmp_path / "flat" / "renamed.vsp").unlink()
    with pytest.raises(DataError, match=r"^ucy/original_vsp/a\.vsp is not in .*flat .*nothing was installed"):
        dl.download("nba", tmp_path / "dest-partial", tmp_path / "flat", log=lambda s: None)
    assert not (tmp_path / "dest-partial").exists()
