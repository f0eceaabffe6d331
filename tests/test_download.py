import hashlib
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from pipelines.config import load_config
from pipelines.download import download
from pipelines.errors import NetworkError


class Deposit:
    """A fake Zenodo record (and Dryad dataset) served from memory on 127.0.0.1."""

    def __init__(self):
        self.files = {f"0{i}M_1.edf": bytes((i * 7 + j) % 251 for j in range(300_000 + i)) for i in range(1, 4)}
        self.bad_checksum = set()
        self.drop_once = set()
        self.requests = []
        self.zenodo = True
        self.names = {}  # listed name -> served file (untrusted listings)
        self.listed_size = {}  # listed size overrides (a body longer than listed)
        self.redirect = {}  # path -> Location


class Handler(BaseHTTPRequestHandler):
    def log_message(self, *args):
        pass

    def _json(self, obj, code=200):
        body = json.dumps(obj).encode()
        self.send_response(code)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self):
        dep: Deposit = self.server.deposit
        dep.requests.append((self.path, self.headers.get("Range")))
        md5 = lambda name, blob: hashlib.md5(b"x" + blob if name in dep.bad_checksum else blob).hexdigest()
        if self.path in dep.redirect:
            self.send_response(302)
            self.send_header("Location", dep.redirect[self.path])
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        if self.path == "/api/records/8284057":
            if not dep.zenodo:
                return self._json({"message": "gone"}, 410)
            return self._json({"files": [
                {"key": dep.names.get(n, n), "size": dep.listed_size.get(n, len(b)), "checksum": f"md5:{md5(n, b)}",
                 "links": {"self": f"/api/records/8284057/files/{n}/content"}} for n, b in dep.files.items()]})
        if self.path == "/dryad/dataset":
            return self._json({"_links": {"stash:version": {"href": "/dryad/versions/1"}}})
        if self.path == "/dryad/versions/1":
            return self._json({"_links": {"stash:files": {"href": "/dryad/versions/1/files"}}})
        if self.path == "/dryad/versions/1/files":
            return self._json({"_embedded": {"stash:files": [
                {"path": n, "size": len(b), "digestType": "md5", "digest": md5(n, b),
                 "_links": {"stash:download": {"href": f"/api/records/8284057/files/{n}/content"}}}
                for n, b in dep.files.items()]}})
        name = self.path.split("/")[-2] if self.path.endswith("/content") else None
        if name not in dep.files:
            return self._json({"message": "not found"}, 404)
        blob, start = dep.files[name], 0
        rng = self.headers.get("Range")
        if rng:
            start = int(rng.split("=")[1].split("-")[0])
            self.send_response(206)
            self.send_header("Content-Range", f"bytes {start}-{len(blob) - 1}/{len(blob)}")
        else:
            self.send_response(200)
        self.send_header("Content-Length", str(len(blob) - start))
        self.end_headers()
        if name in dep.drop_once and not rng:
            dep.drop_once.discard(name)
            self.wfile.write(blob[: len(blob) // 2])
            self.wfile.flush()
            self.connection.shutdown(2)  # connection dropped mid-file
            return
        self.wfile.write(blob[start:])


@pytest.fixture()
def server():
    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    srv.deposit = Deposit()
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def cfg_for(srv, **dl):
    host = f"http://127.0.0.1:{srv.server_address[1]}"
    base = {"zenodo_api": f"{host}/api/records/8284057", "dryad_api": f"{host}/dryad/dataset", "timeout_s": 5.0,
            "chunk_bytes": 65536}
    base.update(dl)
    return load_config(None, {"download": base})


def test_fresh_download_then_rerun_downloads_nothing(server, tmp_path):
    cfg = cfg_for(server)
    rep = download(tmp_path, cfg)
    assert rep["source"] == "zenodo" and sorted(rep["downloaded"]) == sorted(server.deposit.files)
    for name, blob in server.deposit.files.items():
        assert (tmp_path / name).read_bytes() == blob
    n_requests = len(server.deposit.requests)
    again = download(tmp_path, cfg)
    assert again["downloaded"] == [] and len(again["skipped"]) == 3 and again["bytes"] == 0
    assert len(server.deposit.requests) == n_requests + 1  # only the listing


def test_dropped_connection_resumes_with_range(server, tmp_path):
    server.deposit.drop_once.add("02M_1.edf")
    rep = download(tmp_path, cfg_for(server))
    assert "02M_1.edf" in rep["downloaded"]
    assert (tmp_path / "02M_1.edf").read_bytes() == server.deposit.files["02M_1.edf"]
    ranges = [r for p, r in server.deposit.requests if "02M_1.edf" in p and r]
    assert ranges == [f"bytes={len(server.deposit.files['02M_1.edf']) // 2}-"]


def test_checksum_mismatch_is_quarantined_and_reported(server, tmp_path):
    server.deposit.bad_checksum.add("03M_1.edf")
    rep = download(tmp_path, cfg_for(server))
    assert rep["quarantined"] == ["03M_1.edf"]
    assert not (tmp_path / "03M_1.edf").exists()
    assert (tmp_path / "quarantine" / "03M_1.edf").exists()
    assert not list(tmp_path.glob("*.part"))


def test_dryad_fallback(server, tmp_path):
    server.deposit.zenodo = False
    rep = download(tmp_path, cfg_for(server))
    assert rep["source"] == "dryad" and len(rep["downloaded"]) == 3


def test_no_network_fails_fast_and_suggests_synth(tmp_path, monkeypatch):
    import socket

    from pipelines import download as D

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there: connection refused, like an offline machine
    cfg = load_config(None, {"download": {"zenodo_api": f"http://127.0.0.1:{port}/api/records/8284057",
                                          "dryad_api": f"http://127.0.0.1:{port}/dryad"}})
    timeouts = []
    real_open = D._open
    monkeypatch.setattr(D, "_open", lambda req, timeout: timeouts.append(timeout) or real_open(req, timeout))
    with pytest.raises(NetworkError, match="drowsy synth"):
        download(tmp_path / "dl", cfg)
    # fast by construction, not by a stopwatch: every attempt carries the configured timeout, and
    # a refused connection is not retried more than download.retries times per source
    assert timeouts and set(timeouts) == {cfg["download"]["timeout_s"]}
    assert len(timeouts) <= 2 * (cfg["download"]["retries"] + 1)


# ----------------------------------------------------------------------------- untrusted listings
def _nothing_written(root, dest):
    outside = [p for p in root.rglob("*") if p.is_file() and dest not in p.parents]
    return not outside and (not dest.exists() or not any(dest.rglob("*")))


@pytest.mark.parametrize("bad", ["../../escaped.txt", "/abs/x", "a/b", "..\\x", "..", "x\x00y", "tab\tname",
                                 "QUARANTINE", "01M_1.edf.PART", "con", "LPT1.txt", "C:evil"])
def test_traversal_and_reserved_names_are_refused_before_any_byte(server, tmp_path, bad):
    server.deposit.names["02M_1.edf"] = bad
    dest = tmp_path / "a" / "b" / "dddb"
    with pytest.raises(NetworkError, match="refusing the listing") as exc:
        download(dest, cfg_for(server))
    assert "\n" not in str(exc.value) and "nothing was written" in str(exc.value)
    assert _nothing_written(tmp_path, dest)
    assert not any("/content" in p for p, _ in server.deposit.requests)  # not one file was requested


def test_real_dddb_layout_passes(server, tmp_path):
    names = ["01M_1.edf", "01M_1_annotations.edf", "README.md"]
    server.deposit.files = {n: bytes(range(200)) * (i + 1) for i, n in enumerate(names)}
    rep = download(tmp_path, cfg_for(server))
    assert sorted(rep["downloaded"]) == sorted(names)


def test_listing_larger_than_free_space_is_refused(server, tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10 ** 9, 10 ** 9 - 1000, 1000))
    with pytest.raises(NetworkError, match=r"needs 0\.9 MB more and only 0\.0 MB are free"):
        download(tmp_path / "dl", cfg_for(server))
    assert not (tmp_path / "dl").exists()


def test_body_longer_than_listed_is_stopped_and_quarantined(server, tmp_path):
    server.deposit.listed_size["02M_1.edf"] = 1000
    with pytest.raises(NetworkError, match="more than the listed 1000 bytes"):
        download(tmp_path, cfg_for(server))
    q = tmp_path / "quarantine" / "02M_1.edf"
    assert q.is_file() and q.stat().st_size == 1000  # not one byte past the listed size
    assert not (tmp_path / "02M_1.edf").exists() and not list(tmp_path.glob("*.part"))


def test_redirect_to_plain_http_elsewhere_is_refused(server, tmp_path):
    server.deposit.redirect["/api/records/8284057/files/01M_1.edf/content"] = "http://example.invalid/x"
    with pytest.raises(NetworkError, match="refusing a redirect to http://example.invalid/x"):
        download(tmp_path, cfg_for(server))
    assert not (tmp_path / "01M_1.edf").exists() and not list(tmp_path.glob("*.part"))


def test_redirect_on_the_same_host_is_followed_and_reported(server, tmp_path):
    host = f"http://127.0.0.1:{server.server_address[1]}"
    server.deposit.redirect["/api/records/8284057/files/01M_1.edf/content"] = f"{host}/mirror/01M_1.edf/content"
    rep = download(tmp_path, cfg_for(server))
    assert rep["final_urls"]["01M_1.edf"] == f"{host}/mirror/01M_1.edf/content"
    assert (tmp_path / "01M_1.edf").read_bytes() == server.deposit.files["01M_1.edf"]


def test_redirect_loop_stops_after_a_few_hops(server, tmp_path):
    server.deposit.redirect["/api/records/8284057/files/01M_1.edf/content"] = "/loop/a"
    server.deposit.redirect["/loop/a"] = "/loop/b"
    server.deposit.redirect["/loop/b"] = "/loop/a"
    with pytest.raises(NetworkError, match="redirect"):
        download(tmp_path, cfg_for(server))
