"""Stream images to the tev viewer (https://github.com/Tom94/tev) over its TCP protocol.

tev (a primary instance) listens on 127.0.0.1:14158. A message is a
little-endian ``uint32`` total length (the 4 bytes of the length included)
followed by a payload: a ``uint8`` type, then the fields in order — ``bool``
as one byte, strings UTF-8 and NUL-terminated, ``int32``/``int64``/``float32``
little-endian. The messages used here:

* CreateImage (4): grab_focus, name, width, height, n_channels, channel names;
* UpdateImageV3 (6): grab_focus, name, n_channels, channel names, x, y, width,
  height, per channel an int64 offset, per channel an int64 stride, then the
  float32 pixels of the (x, y, width, height) window: channel c of pixel p is
  value[offset_c + p · stride_c] (p row-major in the window);
* CloseImage (2): name.

Written here from that description (the PyPI client is GPL). An update is
split into row bands of at most :data:`MAX_PACKET` bytes.
"""
from __future__ import annotations

import socket
import struct

import numpy as np

from iblkit.errors import IblkitError

DEFAULT_ADDRESS = "127.0.0.1:14158"
CLOSE_IMAGE, CREATE_IMAGE, UPDATE_IMAGE_V3 = 2, 4, 6
#: the largest message sent at once (tev grows its receive buffer to fit, but keep it moderate)
MAX_PACKET = 1 << 24


def _string(s: str) -> bytes:
    b = str(s).encode("utf-8")
    if b"\0" in b:
        raise IblkitError(f"a tev image or channel name cannot hold a NUL character: {s!r}")
    return b + b"\0"


def _message(kind: int, body: bytes) -> bytes:
    return struct.pack("<IB", 5 + len(body), kind) + body


def create_image_message(name: str, width: int, height: int, channels=("R", "G", "B"),
                         grab_focus: bool = True) -> bytes:
    """CreateImage: an empty *width* × *height* image of *channels* named *name*."""
    body = struct.pack("<?", grab_focus) + _string(name) + struct.pack("<iii", width, height, len(channels))
    return _message(CREATE_IMAGE, body + b"".join(_string(c) for c in channels))


def update_image_messages(name: str, pixels: np.ndarray, channels=("R", "G", "B"), x: int = 0, y: int = 0,
                          grab_focus: bool = False) -> list[bytes]:
    """UpdateImageV3 messages writing *pixels* (H, W, C) float32 at (x, y), in row bands (interleaved:
    offset_c = c, stride = C)."""
    a = np.ascontiguousarray(np.asarray(pixels, dtype="<f4"))
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    if c != len(channels):
        raise IblkitError(f"{c} channels of pixels but {len(channels)} channel names")
    head = struct.pack("<?", grab_focus) + _string(name) + struct.pack("<i", c) + b"".join(_string(n) for n in channels)
    rows = max(1, MAX_PACKET // max(1, w * c * 4))
    out = []
    for r0 in range(0, h, rows):
        band = a[r0:r0 + rows]
        body = (head + struct.pack("<iiii", x, y + r0, w, band.shape[0])
                + struct.pack(f"<{c}q", *range(c)) + struct.pack(f"<{c}q", *([c] * c)) + band.tobytes())
        out.append(_message(UPDATE_IMAGE_V3, body))
    return out


def close_image_message(name: str) -> bytes:
    return _message(CLOSE_IMAGE, _string(name))


def parse_address(address: str | None) -> tuple[str, int]:
    """``HOST:PORT`` (or ``HOST``, or ``:PORT``) → (host, port); None → tev's default 127.0.0.1:14158."""
    text = DEFAULT_ADDRESS if address in (None, "") else str(address)
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "14158")
    try:
        p = int(port)
    except ValueError:
        p = -1
    if not 0 < p < 65536:
        raise IblkitError(f"not a tev address: {text!r}", path="--tev", hint="HOST:PORT, e.g. 127.0.0.1:14158")
    return host or "127.0.0.1", p


class TevClient:
    """One connection to a running tev; :meth:`show` creates or updates an image (H, W, 3) by name."""

    def __init__(self, address: str | None = None, timeout: float = 5.0):
        self.host, self.port = parse_address(address)
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=timeout)
        except OSError as e:
            raise IblkitError(f"could not connect to tev at {self.host}:{self.port} ({e.strerror or e})",
                              path="--tev", hint="start tev first (it listens on 127.0.0.1:14158), or give "
                                                 "--tev HOST:PORT") from None
        self._sizes: dict[str, tuple] = {}

    def send(self, data: bytes) -> None:
        try:
            self._sock.sendall(data)
        except OSError as e:
            raise IblkitError(f"the connection to tev at {self.host}:{self.port} broke ({e.strerror or e})",
                              path="--tev") from None

    def show(self, name: str, image: np.ndarray, channels=("R", "G", "B"), grab_focus: bool = False) -> None:
        """Send *image* (H, W, C) linear float as image *name* (created on first use or a size change)."""
        a = np.asarray(image, np.float32)
        a = a[:, :, None] if a.ndim == 2 else a[:, :, :len(channels)]
        size = (a.shape[0], a.shape[1], tuple(channels))
        if self._sizes.get(name) != size:
            self.send(create_image_message(name, a.shape[1], a.shape[0], channels, grab_focus=True))
            self._sizes[name] = size
        for m in update_image_messages(name, a, channels, grab_focus=grab_focus):
            self.send(m)

    def close(self) -> None:
        try:
            self._sock.close()
        except OSError:  # pragma: no cover - closing a socket does not fail in practice
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
