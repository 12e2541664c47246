"""Chunks of a trajectory store: the codec chain every array is written with (a compressor, then a crc32c
checksum of each chunk) and why a chunk fails to read (missing, cut short, changed, undecodable).
`TrajectoryStore` uses these to refuse damage by name rather than read it as zeros."""

from __future__ import annotations

from typing import Any


def compressors(codec: str, level: int | None = None) -> list:
    """The codec chain of an array: the compressor (at `level`, or the codec's default), then a crc32c
    checksum of every chunk (so damage is caught when the chunk is read, before the decompressor sees it)."""
    import zarr

    if codec == "zstd":  # plain zstd 3: the size of blosc-zstd 3, twice as fast both ways (docs/dataset.md, "Codecs")
        chain = [zarr.codecs.ZstdCodec(level=level or 3)]
    elif codec == "lz4":
        chain = [zarr.codecs.BloscCodec(cname="lz4", clevel=level or 5, shuffle="noshuffle")]
    else:
        chain = []
    return [*chain, zarr.codecs.Crc32cCodec()]


def chunk_keys(arr: Any, start: int, stop: int) -> list[str]:
    """Keys (relative to the array) of the chunks holding rows start..stop-1 (arrays chunk only rows)."""
    step = arr.chunks[0]
    tail = (0,) * (len(arr.shape) - 1)
    return [arr.metadata.encode_chunk_key((c, *tail)) for c in range(start // step, (stop - 1) // step + 1)]


def has_checksum(arr: Any) -> bool:
    return any(type(c).__name__ == "Crc32cCodec" for c in arr.compressors)


def chunk_exists(arr: Any, key: str) -> bool:
    from zarr.core.sync import sync

    return bool(sync(arr.store.exists(f"{arr.path}/{key}")))


def raw_chunk(arr: Any, key: str) -> bytes | None:
    from zarr.core.buffer import default_buffer_prototype
    from zarr.core.sync import sync

    buf = sync(arr.store.get(f"{arr.path}/{key}", prototype=default_buffer_prototype()))
    return None if buf is None else buf.to_bytes()


def blosc_header_problem(arr: Any, raw: bytes) -> str | None:
    """For a chunk without a checksum: does its blosc header agree with its size? (None when it does.)"""
    if not any(type(c).__name__ == "BloscCodec" for c in arr.compressors):
        return None
    if len(raw) < 16:
        return f"{len(raw)} bytes, shorter than a blosc header"
    cbytes = int.from_bytes(raw[12:16], "little")
    if cbytes != len(raw):
        return f"{len(raw)} bytes on disk, its header says {cbytes}: truncated or overwritten"
    return None


def decode_problem(arr: Any, key: str) -> str | None:
    """Why the chunk `key` of `arr` fails to decode (None if it decodes)."""
    step = arr.chunks[0]
    start = int(key.split("/")[1]) * step
    try:
        arr[start:min(start + step, arr.shape[0])]
    except Exception as exc:  # noqa: BLE001 - any decode failure is damage
        return decode_reason(exc)
    return None


def decode_reason(exc: Exception) -> str:
    if "checksum" in str(exc):
        return "its crc32c checksum does not match: the file was changed or cut short"
    return f"it does not decode ({exc.__class__.__name__}: {str(exc)[:60]})"
