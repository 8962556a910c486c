"""On-disk storage of a fault dataset: atomic writes, SHA-256 checksums, shard records, the manifest, verification.

Layout of a dataset folder ``DIR`` (the split is in the path, hive style, not a column of the files)::

    DIR/manifest.json                                    written last
    DIR/recipe.toml                                      the recipe's source text
    DIR/episodes/split=<split>/part-<shard:05d>.parquet  one row per episode
    DIR/samples/split=<split>/part-<shard:05d>.parquet   one row per sample
    DIR/true/split=<split>/part-<shard:05d>.parquet      true SI channels, one row per sample (optional)
    DIR/twins/split=<split>/part-<shard:05d>.parquet     healthy twins' samples (optional)
    DIR/shards/split=<split>/part-<shard:05d>.json       shard record, written after the shard's Parquet files

The manifest is a JSON object with at least ``format`` (``"ema-env-dataset"``), ``format_version`` (1),
``name``, ``recipe_hash``, ``recipe``, ``splits`` and ``files``: a list of `FileRecord` dicts
(``path`` relative to ``DIR`` in POSIX form, ``sha256`` hex digest, ``rows`` (Parquet row count, 0 for other
files), ``bytes`` (size in bytes)). The manifest does not list itself.

Every refusal is a `DatasetError` whose message starts with the relative path of the file at fault.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Iterable, Mapping

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = [
    "DatasetError", "FileRecord", "SPLITS", "DATA_KINDS", "FORMAT", "FORMAT_VERSION", "MANIFEST_NAME",
    "REQUIRED_MANIFEST_KEYS", "ROW_GROUP_SIZE_ROWS", "parquet_bytes", "table_from_parquet_bytes", "atomic_write",
    "sha256_file", "part_path", "shard_record_path", "write_shard_record", "read_shard_record", "shard_is_valid",
    "write_manifest", "read_manifest", "manifest_files", "verify", "split_of",
]

#: The splits a dataset may hold.
SPLITS = ("train", "val", "test", "test_shift")
#: The folders holding Parquet parts (one sub-folder ``split=<split>`` per split).
DATA_KINDS = ("episodes", "samples", "true", "twins")
#: Value of the manifest's ``format`` key and its ``format_version``.
FORMAT = "ema-env-dataset"
FORMAT_VERSION = 1
MANIFEST_NAME = "manifest.json"
REQUIRED_MANIFEST_KEYS = ("format", "format_version", "name", "recipe_hash", "recipe", "splits", "files")
#: Rows per Parquet row group (fixed, so that the same table always gives the same bytes).
ROW_GROUP_SIZE_ROWS = 65536
#: zstd level of the Parquet pages.
_ZSTD_LEVEL = 3
_CHUNK_BYTES = 1 << 20
_SHARD_RE = re.compile(r"^part-(\d{5,})\.(parquet|json)$")


class DatasetError(ValueError):
    """A dataset file is missing, corrupt or inconsistent; the message starts with the file's relative path."""


@dataclass(frozen=True)
class FileRecord:
    """One file of a dataset: ``path`` relative to the dataset folder (POSIX), ``sha256`` hex digest of its
    bytes, ``rows`` (Parquet row count; 0 for a non-Parquet file) and ``bytes`` (size in bytes)."""

    path: str
    sha256: str
    rows: int
    bytes: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the keys ``path``, ``sha256``, ``rows``, ``bytes``."""
        return {"path": self.path, "sha256": self.sha256, "rows": int(self.rows), "bytes": int(self.bytes)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FileRecord:
        """The record of `to_dict`'s output; `DatasetError` if a key is missing or has the wrong type."""
        try:
            path, sha, rows, size = data["path"], data["sha256"], data["rows"], data["bytes"]
        except (KeyError, TypeError) as exc:
            raise DatasetError(f"file record {data!r}: missing key {exc}") from None
        if not isinstance(path, str) or not isinstance(sha, str) or not re.fullmatch(r"[0-9a-f]{64}", sha):
            raise DatasetError(f"{path}: file record needs a str path and a 64-hex-digit sha256, got {data!r}")
        if isinstance(rows, bool) or not isinstance(rows, int) or rows < 0 \
                or isinstance(size, bool) or not isinstance(size, int) or size < 0:
            raise DatasetError(f"{path}: file record needs integer rows >= 0 and bytes >= 0, got {data!r}")
        return cls(path=_check_relative(path), sha256=sha, rows=rows, bytes=size)


def _check_relative(relative: str) -> str:
    """``relative`` if it is a clean relative POSIX path inside the dataset folder, else `DatasetError`."""
    p = PurePosixPath(relative)
    if not relative or p.is_absolute() or "\\" in relative or any(part in ("", ".", "..") for part in
                                                                   relative.split("/")):
        raise DatasetError(f"{relative!r}: not a relative POSIX path inside the dataset folder")
    return relative


def _check_split(split: str) -> str:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; allowed: {', '.join(SPLITS)}")
    return split


def part_path(kind: str, split: str, shard: int) -> str:
    """Relative path of a shard's Parquet part, e.g. ``samples/split=train/part-00003.parquet``."""
    if kind not in DATA_KINDS:
        raise ValueError(f"unknown kind {kind!r}; allowed: {', '.join(DATA_KINDS)}")
    return f"{kind}/split={_check_split(split)}/part-{int(shard):05d}.parquet"


def shard_record_path(split: str, shard: int) -> str:
    """Relative path of a shard record, e.g. ``shards/split=train/part-00003.json``."""
    return f"shards/split={_check_split(split)}/part-{int(shard):05d}.json"


# --- Parquet bytes ---------------------------------------------------------------------------------

def parquet_bytes(table: pa.Table, byte_stream_split: bool = False) -> bytes:
    """``table`` as Parquet bytes: zstd pages, statistics, fixed row groups of `ROW_GROUP_SIZE_ROWS` rows.

    ``byte_stream_split``: float columns in Parquet's BYTE_STREAM_SPLIT encoding instead of dictionaries,
    for smooth, unquantised signals (the true channels: 35 % smaller and 6× faster to write than with
    dictionaries); quantised sensor samples compress better with dictionaries. The output holds no
    timestamp, so the same table (and pyarrow version) always gives the same bytes.
    """
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    encoding: dict = {"use_dictionary": True}
    if byte_stream_split and floats:
        encoding = {"use_dictionary": [f.name for f in table.schema if f.name not in floats],
                    "use_byte_stream_split": floats}
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, row_group_size=ROW_GROUP_SIZE_ROWS, version="2.6", compression="zstd",
                   compression_level=_ZSTD_LEVEL, write_statistics=True, data_page_version="1.0",
                   write_page_checksum=True, store_schema=True, **encoding)
    return sink.getvalue().to_pybytes()


def table_from_parquet_bytes(data: bytes) -> pa.Table:
    """The table of Parquet bytes (as written by `parquet_bytes`)."""
    return pq.read_table(pa.BufferReader(data))


# --- atomic writes and checksums -------------------------------------------------------------------

def _fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(root: Path, relative: str, data: bytes, rows: int) -> FileRecord:
    """Write ``data`` to ``root / relative`` atomically and return its `FileRecord` (``rows``: its row count).

    The bytes go to a hidden temporary file in the target's folder, which is flushed, fsync'ed and renamed
    onto the target with `os.replace`; the folder is then fsync'ed. A crash leaves either the old file or
    the new one, never a partial target; the temporary file is removed if the write fails.
    """
    relative = _check_relative(relative)
    target = Path(root) / relative
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    _fsync_directory(target.parent)
    return FileRecord(path=relative, sha256=hashlib.sha256(data).hexdigest(), rows=int(rows), bytes=len(data))


def sha256_file(path: Path) -> str:
    """SHA-256 hex digest of a file, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK_BYTES):
            digest.update(chunk)
    return digest.hexdigest()


def _json_bytes(obj: Any, relative: str) -> bytes:
    """Strict JSON (no NaN or infinity), sorted keys, indent 2; `DatasetError` naming ``relative`` otherwise."""
    try:
        text = json.dumps(obj, sort_keys=True, indent=2, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{relative}: not writable as strict JSON ({exc})") from None
    return (text + "\n").encode("utf-8")


def _as_record(entry: FileRecord | Mapping[str, Any]) -> FileRecord:
    return entry if isinstance(entry, FileRecord) else FileRecord.from_dict(entry)


# --- shard records ---------------------------------------------------------------------------------

def write_shard_record(root: Path, split: str, shard: int, episodes_range: tuple[int, int],
                       files: Iterable[FileRecord | Mapping[str, Any]]) -> FileRecord:
    """Write ``shards/split=<split>/part-<shard>.json`` atomically: ``{"split", "shard", "episodes":
    [first_id, last_id + 1], "files": [FileRecord dicts]}``; write it after the shard's Parquet files."""
    first, stop = (int(v) for v in episodes_range)
    if stop < first:
        raise ValueError(f"episodes_range must be (first_id, last_id + 1) with last >= first - 1, got "
                         f"{episodes_range!r}")
    record = {"split": _check_split(split), "shard": int(shard), "episodes": [first, stop],
              "files": [_as_record(f).to_dict() for f in files]}
    relative = shard_record_path(split, shard)
    return atomic_write(root, relative, _json_bytes(record, relative), rows=0)


def read_shard_record(root: Path, split: str, shard: int) -> dict[str, Any] | None:
    """The shard record of ``split``/``shard`` as written (``"files"``: `FileRecord` dicts); None if there is
    none. `DatasetError` (naming the record) if it is not valid JSON or does not describe that shard.
    """
    relative = shard_record_path(split, shard)
    path = Path(root) / relative
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    try:
        record = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{relative}: not valid JSON ({exc})") from None
    if not isinstance(record, dict) or not {"split", "shard", "episodes", "files"} <= set(record):
        raise DatasetError(f"{relative}: a shard record needs the keys split, shard, episodes, files")
    if record["split"] != split or record["shard"] != int(shard):
        raise DatasetError(f"{relative}: describes split {record['split']!r} shard {record['shard']!r}")
    episodes = record["episodes"]
    if not (isinstance(episodes, list) and len(episodes) == 2 and all(isinstance(v, int) for v in episodes)):
        raise DatasetError(f"{relative}: 'episodes' must be [first_id, last_id + 1], got {episodes!r}")
    try:
        record["files"] = [FileRecord.from_dict(f).to_dict() for f in record["files"]]
    except (DatasetError, TypeError) as exc:
        raise DatasetError(f"{relative}: bad file entry: {exc}") from None
    return record


def _file_problems(root: Path, rec: FileRecord, check_rows: bool = True) -> list[str]:
    """Every way the file of ``rec`` differs from its record (empty: it matches)."""
    path = Path(root) / rec.path
    if not path.is_file():
        return [f"{rec.path}: missing"]
    problems = []
    size = path.stat().st_size
    if size != rec.bytes:
        problems.append(f"{rec.path}: size {size} bytes, the record says {rec.bytes}")
    else:
        digest = sha256_file(path)
        if digest != rec.sha256:
            problems.append(f"{rec.path}: sha256 {digest} does not match the record's {rec.sha256}")
    if check_rows and rec.path.endswith(".parquet"):
        try:
            rows = pq.read_metadata(path).num_rows
        except (OSError, pa.ArrowException) as exc:
            problems.append(f"{rec.path}: not a readable Parquet file ({exc})")
        else:
            if rows != rec.rows:
                problems.append(f"{rec.path}: {rows} rows, the record says {rec.rows}")
    return problems


def shard_is_valid(root: Path, record: Mapping[str, Any]) -> bool:
    """True if every file of a shard record exists with its recorded size and SHA-256 (a shard to keep)."""
    try:
        files = [_as_record(f) for f in record["files"]]
    except (DatasetError, KeyError, TypeError):
        return False
    return all(not _file_problems(root, rec, check_rows=False) for rec in files)


# --- the manifest ----------------------------------------------------------------------------------

def _manifest_problem(manifest: Any) -> str | None:
    if not isinstance(manifest, dict):
        return "not a JSON object"
    missing = [k for k in REQUIRED_MANIFEST_KEYS if k not in manifest]
    if missing:
        return f"missing key(s) {', '.join(missing)}"
    if manifest["format"] != FORMAT:
        return f"format is {manifest['format']!r}, expected {FORMAT!r}"
    if manifest["format_version"] != FORMAT_VERSION:
        return f"format_version is {manifest['format_version']!r}, this version reads {FORMAT_VERSION}"
    if not isinstance(manifest["files"], list):
        return "'files' must be a list of file records"
    return None


def manifest_files(manifest: Mapping[str, Any]) -> list[FileRecord]:
    """The `FileRecord` of every file the manifest lists; `DatasetError` naming ``manifest.json`` if one is
    malformed or listed twice."""
    records, seen = [], set()
    for entry in manifest["files"]:
        try:
            rec = _as_record(entry)
        except DatasetError as exc:
            raise DatasetError(f"{MANIFEST_NAME}: bad file entry: {exc}") from None
        if rec.path in seen:
            raise DatasetError(f"{MANIFEST_NAME}: {rec.path} is listed twice")
        seen.add(rec.path)
        records.append(rec)
    return records


def write_manifest(root: Path, manifest: Mapping[str, Any]) -> FileRecord:
    """Write ``manifest.json`` atomically (JSON, sorted keys, indent 2); write it after every other file.

    ``files`` entries may be `FileRecord` objects or their dicts. `DatasetError` if a required key is
    missing or the format is not ``ema-env-dataset`` version 1.
    """
    data = dict(manifest)
    if isinstance(data.get("files"), (list, tuple)):
        data["files"] = [_as_record(f).to_dict() for f in data["files"]]
    problem = _manifest_problem(data)
    if problem:
        raise DatasetError(f"{MANIFEST_NAME}: refusing to write: {problem}")
    manifest_files(data)
    return atomic_write(root, MANIFEST_NAME, _json_bytes(data, MANIFEST_NAME), rows=0)


def read_manifest(root: Path) -> dict[str, Any]:
    """The manifest of the dataset in ``root``; `DatasetError` naming ``manifest.json`` if it is missing,
    truncated, not valid JSON, lacks a required key or has another format or version."""
    path = Path(root) / MANIFEST_NAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatasetError(f"{MANIFEST_NAME}: missing in {root} (not a dataset, or its writing never "
                           f"finished)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{MANIFEST_NAME}: unreadable ({exc})") from None
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{MANIFEST_NAME}: not valid JSON, truncated or corrupt ({exc})") from None
    problem = _manifest_problem(manifest)
    if problem:
        raise DatasetError(f"{MANIFEST_NAME}: {problem}")
    manifest_files(manifest)
    return manifest


# --- verification ----------------------------------------------------------------------------------

def _stray_files(root: Path, listed: set[str]) -> list[str]:
    """Relative paths of the files under the Parquet folders that the manifest does not list."""
    strays = []
    for kind in DATA_KINDS:
        base = Path(root) / kind
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*")):
            if path.is_file():
                relative = path.relative_to(root).as_posix()
                if relative not in listed:
                    strays.append(relative)
    return strays


def verify(root: Path) -> list[str]:
    """Every problem of the dataset in ``root``, one string each starting with the file's relative path;
    an empty list means the dataset is valid.

    Checks the manifest, then for every file it lists: present, byte size, SHA-256 and, for Parquet, the
    row count of the footer; and reports the files under episodes/, samples/, true/ and twins/ that the
    manifest does not list (stray or partial files).
    """
    root = Path(root)
    try:
        records = manifest_files(read_manifest(root))
    except DatasetError as exc:
        return [str(exc)]
    problems = []
    for rec in records:
        problems.extend(_file_problems(root, rec))
    listed = {rec.path for rec in records}
    problems.extend(f"{p}: not listed in {MANIFEST_NAME} (stray or partial file)" for p in _stray_files(root, listed))
    return problems


def split_of(relative: str) -> tuple[str, str] | None:
    """``(kind, split)`` of a Parquet part's relative path such as ``samples/split=train/part-00000.parquet``;
    None for any other path."""
    parts = relative.split("/")
    if len(parts) != 3 or parts[0] not in DATA_KINDS or not parts[1].startswith("split=") \
            or not _SHARD_RE.match(parts[2]) or not parts[2].endswith(".parquet"):
        return None
    return parts[0], parts[1][len("split="):]
