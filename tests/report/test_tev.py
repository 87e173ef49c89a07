"""``--tev``: the tev client against a small fake tev (a TCP server that parses its protocol here)."""
import json
import socket
import struct
import threading

import numpy as np
import pytest

from iblkit.cli import main
from iblkit.errors import IblkitError


class FakeTev:
    """Accepts one connection on 127.0.0.1 and records every message it reads until the client closes."""

    def __init__(self):
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.port = self.server.getsockname()[1]
        self.data = b""
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        conn, _ = self.server.accept()
        with conn:
            while chunk := conn.recv(1 << 16):
                self.data += chunk
        self.server.close()

    def messages(self) -> list[dict]:
        self.thread.join(timeout=30)
        assert not self.thread.is_alive()
        out, i = [], 0
        while i < len(self.data):
            (n,) = struct.unpack_from("<I", self.data, i)        # total length, these 4 bytes included
            out.append(_parse(self.data[i + 4:i + n]))
            i += n
        assert i == len(self.data)
        return out


def _parse(m: bytes) -> dict:
    """One tev message (its type byte and fields, as tev's IPC reads them)."""
    pos = [1]

    def take(fmt):
        v = struct.unpack_from("<" + fmt, m, pos[0])
        pos[0] += struct.calcsize("<" + fmt)
        return v if len(v) > 1 else v[0]

    def string():
        end = m.index(b"\0", pos[0])
        s = m[pos[0]:end].decode()
        pos[0] = end + 1
        return s

    kind = m[0]
    if kind == 4:
        d = {"type": "create", "focus": take("?"), "name": string()}
        d["width"], d["height"], nc = take("iii")
        d["channels"] = [string() for _ in range(nc)]
    elif kind == 6:
        d = {"type": "update", "focus": take("?"), "name": string()}
        nc = take("i")
        d["channels"] = [string() for _ in range(nc)]
        d["x"], d["y"], d["width"], d["height"] = take("iiii")
        off = np.atleast_1d(take(f"{nc}q"))
        stride = np.atleast_1d(take(f"{nc}q"))
        vals = np.frombuffer(m[pos[0]:], "<f4")
        npx = d["width"] * d["height"]
        assert len(vals) >= (off + (npx - 1) * stride + 1).max()
        d["pixels"] = np.stack([vals[off[c] + np.arange(npx) * stride[c]] for c in range(nc)], -1).reshape(
            d["height"], d["width"], nc)
    else:
        d = {"type": kind}
    return d


def _assemble(msgs, name):
    """The image tev would show after these messages."""
    img = None
    for m in msgs:
        if m["type"] == "create" and m["name"] == name:
            img = np.zeros((m["height"], m["width"], len(m["channels"])), np.float32)
        elif m["type"] == "update" and m["name"] == name:
            img[m["y"]:m["y"] + m["height"], m["x"]:m["x"] + m["width"]] = m["pixels"]
    return img


def test_client_creates_and_fills_an_image_in_bands(monkeypatch):
    from iblkit.report import tev
    monkeypatch.setattr(tev, "MAX_PACKET", 4096)      # several bands for a 37 × 23 image
    rng = np.random.default_rng(4)
    img = rng.normal(size=(23, 37, 3)).astype(np.float32) * 1e3
    fake = FakeTev()
    with tev.TevClient(f"127.0.0.1:{fake.port}") as c:
        c.show("probé", img)
    msgs = fake.messages()
    assert msgs[0] == {"type": "create", "focus": True, "name": "probé", "width": 37, "height": 23,
                       "channels": ["R", "G", "B"]}
    bands = [m for m in msgs[1:] if m["type"] == "update"]
    assert len(bands) == len(msgs) - 1 > 1
    assert np.array_equal(_assemble(msgs, "probé"), img)   # bit-exact float32


def test_render_streams_every_pass(tmp_path):
    scene = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "projection": "orthographic",
                        "ortho_height": 2.2, "width": 12, "height": 8},
             "environment": {"constant": 1.0},
             "objects": [{"name": "ball", "sphere": {"center": [0, 0, 0], "radius": 1.0},
                          "material": {"type": "diffuse", "reflectance": 0.5}}],
             "render": {"spp": 48, "pass_spp": 16, "seed": 3}}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    fake = FakeTev()
    out = tmp_path / "r.exr"
    import io
    from contextlib import redirect_stdout
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["render", str(tmp_path / "scene.json"), "--out", str(out), "--json",
                     "--tev", f"127.0.0.1:{fake.port}"]) == 0
    summary = json.loads(buf.getvalue())
    msgs = fake.messages()
    assert [m["type"] for m in msgs][:1] == ["create"]
    updates = [m for m in msgs if m["type"] == "update"]
    assert len(updates) == summary["passes"] > 1               # one update per pass
    from iblkit.io import read_image
    assert np.array_equal(_assemble(msgs, "r.exr"), read_image(out))   # the last pass is the written image
    first = updates[0]["pixels"]
    assert not np.array_equal(first, updates[-1]["pixels"])   # progressive: the passes differ


def test_no_tev_running_is_a_clear_error(capsys):
    from iblkit.report.tev import TevClient
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                                  # nothing listens there now
    with pytest.raises(IblkitError) as e:
        TevClient(f"127.0.0.1:{port}", timeout=2)
    assert "could not connect to tev" in str(e.value) and "start tev" in (e.value.hint or "")
    with pytest.raises(IblkitError):
        TevClient("127.0.0.1:notaport")


def test_render_with_no_tev_fails_before_rendering(tmp_path, capsys):
    scene = {"camera": {"position": [0, 0, 10], "look_at": [0, 0, 0], "width": 4, "height": 4},
             "environment": {"constant": 1.0}, "render": {"spp": 4}}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    out = tmp_path / "r.exr"
    assert main(["render", str(tmp_path / "scene.json"), "--out", str(out), "--tev", f"127.0.0.1:{port}"]) == 2
    assert "could not connect to tev" in capsys.readouterr().err and not out.exists()
