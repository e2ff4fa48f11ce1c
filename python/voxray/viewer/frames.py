"""What the viewer sends: images encoded, each behind a JSON header in one binary message."""

from __future__ import annotations

import io
import json
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from PIL import Image


def pack(header: dict, payload: bytes) -> bytes:
    """One binary WebSocket message: uint32 (little-endian) header length, header, payload."""
    h = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack("<I", len(h)) + h + payload


def unpack(data: bytes) -> tuple[dict, bytes]:
    (n,) = struct.unpack_from("<I", data)
    return json.loads(data[4 : 4 + n]), data[4 + n :]


def encode(pixels: np.ndarray, fmt: str) -> bytes:
    """An 8-bit image, (h, w) grey or (h, w, 3) RGB, as JPEG (the coarse frames of a drag)
    or PNG (exact: the pixels :func:`voxray.save_image` writes)."""
    if fmt == "jpeg":
        buf = io.BytesIO()
        Image.fromarray(pixels).save(buf, format="JPEG", quality=85)
        return buf.getvalue()
    return fast_png(pixels)


def fast_png(pixels: np.ndarray) -> bytes:
    """A PNG with no row filter, deflated at level 1 in two halves at once (zlib lets go of
    the interpreter while it works): a 512² frame in about 2 ms, where Pillow's, which tries
    every filter on every row, takes 8 at the same level, for a file about as small (the
    renders are mostly flat or dark)."""
    a = np.ascontiguousarray(pixels, dtype=np.uint8)
    h, w = a.shape[:2]
    colour = 0 if a.ndim == 2 else 2
    rows = np.empty((h, 1 + a[0].size), np.uint8)
    rows[:, 0] = 0  # (filter type None)
    rows[:, 1:] = a.reshape(h, -1)
    data = memoryview(rows.reshape(-1))
    half = (h // 2) * rows.shape[1]
    if h < 64:
        idat = zlib.compress(data, 1)
    else:
        # (raw deflate streams: the first ends on a byte boundary, a sync flush, so the two
        # join into one stream behind one zlib header and one checksum of the whole)
        parts = list(_POOL.map(_deflate, ((data[:half], False), (data[half:], True))))
        idat = b"\x78\x01" + parts[0] + parts[1] + struct.pack(">I", zlib.adler32(data))
    ihdr = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + b"".join(
        _chunk(t, d) for t, d in ((b"IHDR", ihdr), (b"IDAT", idat), (b"IEND", b""))
    )


_POOL = ThreadPoolExecutor(2, thread_name_prefix="voxray-png")


def _deflate(job) -> bytes:
    data, last = job
    z = zlib.compressobj(1, zlib.DEFLATED, -15)
    return z.compress(data) + z.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
