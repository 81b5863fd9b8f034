"""Read the uncompressed OpenEXR files the render worker writes.

Blender writes every render pass (Combined, Depth, IndexOB) into one multilayer EXR. Neither
OpenCV nor Pillow reads multilayer EXR, and Blender's own image API only exposes the first pass
of a loaded file, so the worker writes the file without compression and reads it back here.
Only what Blender produces is supported: scanline images (single- or multi-part), compression
NONE, channel types UINT, HALF and FLOAT.
"""

import struct
from pathlib import Path

import numpy as np

_MAGIC = 20000630
_TILED, _LONG_NAMES, _DEEP, _MULTIPART = 0x200, 0x400, 0x800, 0x1000
_PIXEL_DTYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}


def read_exr_channels(path: str | Path) -> dict[str, np.ndarray]:
    """All channels of an uncompressed scanline EXR file.

    Returns
    -------
    dict mapping the full channel name (e.g. ``"ViewLayer.Depth.Z"``) to a ``(height, width)``
    array of float32 (HALF and FLOAT channels) or uint32, row 0 at the top of the image.
    """
    data = Path(path).read_bytes()
    magic, flags = struct.unpack_from("<ii", data, 0)
    if magic != _MAGIC:
        raise ValueError(f"{path} is not an OpenEXR file")
    if flags & (_TILED | _DEEP):
        raise ValueError(f"{path}: tiled and deep EXR files are not supported")
    offset = 8
    headers = []
    while True:
        header, offset = _read_header(data, offset)
        headers.append(header)
        if not flags & _MULTIPART:
            break
        if data[offset] == 0:
            offset += 1
            break
    channels: dict[str, np.ndarray] = {}
    for part, header in enumerate(headers):
        if header["compression"] != 0:
            raise ValueError(f"{path}: only uncompressed EXR files are supported")
        x_min, y_min, x_max, y_max = header["dataWindow"]
        width, height = x_max - x_min + 1, y_max - y_min + 1
        part_channels = {name: np.empty((height, width), _PIXEL_DTYPES[kind]) for name, kind in header["channels"]}
        chunk_offsets = np.frombuffer(data, "<u8", count=height, offset=offset)
        offset += 8 * height
        for chunk_offset in chunk_offsets:
            position = int(chunk_offset)
            if flags & _MULTIPART:
                (chunk_part,) = struct.unpack_from("<i", data, position)
                if chunk_part != part:
                    raise ValueError(f"{path}: chunk of part {chunk_part} in the table of part {part}")
                position += 4
            y, _size = struct.unpack_from("<ii", data, position)
            position += 8
            for name, kind in header["channels"]:
                dtype = _PIXEL_DTYPES[kind]
                part_channels[name][y - y_min] = np.frombuffer(data, dtype, count=width, offset=position)
                position += width * dtype.itemsize
        for name, values in part_channels.items():
            channels[name] = values.astype(np.float32) if values.dtype.kind == "f" else values
    return channels


def find_channel(channels: dict[str, np.ndarray], suffix: str) -> np.ndarray:
    """The one channel whose name ends with ``suffix`` (e.g. ``"Depth.Z"``)."""
    matches = [name for name in channels if name.endswith(suffix)]
    if len(matches) != 1:
        raise KeyError(f"expected one EXR channel ending in {suffix!r}, found {matches or 'none'} "
                       f"in {sorted(channels)}")
    return channels[matches[0]]


def _read_header(data: bytes, offset: int) -> tuple[dict, int]:
    header: dict = {}
    while data[offset] != 0:
        name, offset = _read_string(data, offset)
        kind, offset = _read_string(data, offset)
        (size,) = struct.unpack_from("<i", data, offset)
        offset += 4
        value = data[offset : offset + size]
        offset += size
        if kind == "chlist":
            header["channels"] = _parse_channel_list(value)
        elif kind == "box2i":
            header[name] = struct.unpack("<iiii", value)
        elif kind == "compression":
            header[name] = value[0]
    return header, offset + 1


def _parse_channel_list(value: bytes) -> list[tuple[str, int]]:
    channels = []
    offset = 0
    while value[offset] != 0:
        name, offset = _read_string(value, offset)
        pixel_type, _linear, _x_sampling, _y_sampling = struct.unpack_from("<iB3xii", value, offset)
        offset += 16
        channels.append((name, pixel_type))
    return channels


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    end = data.index(b"\0", offset)
    return data[offset:end].decode(), end + 1
