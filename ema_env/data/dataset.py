"""Loading a fault dataset written by the generator: `load` one split, then read episodes, causal windows or
a PyTorch dataset from it (`FaultDataset`).

Arrays are in the SI units of the column names (``time_s`` in s, a channel ``x_surface_m`` in m, ...);
labels are the ``class_id`` of each sample (0 healthy, else the episode's fault class).
"""

from __future__ import annotations

import hashlib
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from ema_env.data import store
from ema_env.data.store import SPLITS, DatasetError

__all__ = ["load", "FaultDataset", "record_opened_splits"]

#: The open logs of `record_opened_splits`: every `FaultDataset` made appends (root, split) to each.
_OPEN_LOGS: list[list[tuple[Path, str]]] = []


@contextmanager
def record_opened_splits() -> Iterator[list[tuple[Path, str]]]:
    """A list that receives the (root, split) of every `FaultDataset` opened inside the ``with`` block (how
    the scorer sees which splits a detector reads while it fits)."""
    log: list[tuple[Path, str]] = []
    _OPEN_LOGS.append(log)
    try:
        yield log
    finally:
        _OPEN_LOGS.remove(log)

#: Columns of the samples files that are not measured channels.
_SAMPLE_LABEL_COLUMNS = ("episode_id", "sample", "time_s", "class_id", "fault_active", "severity", "severity_si")
#: Columns of the true-channel files that are not channels.
_TRUE_INDEX_COLUMNS = ("episode_id", "sample", "time_s")


def load(root: str | Path, split: str = "train", verify: bool = True) -> FaultDataset:
    """Open one split of the dataset in ``root``.

    ``verify=True`` checks every file of the manifest (size, SHA-256, Parquet row count; `ema_env.data.store.
    verify`) and raises `DatasetError` listing every bad file; ``verify=False`` skips the checksums and
    warns. `ValueError` for a split that is not one of ``train, val, test, test_shift``; `DatasetError` for
    a split with no files.
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; allowed: {', '.join(SPLITS)}")
    root = Path(root)
    manifest = store.read_manifest(root)
    if verify:
        problems = store.verify(root)
        if problems:
            raise DatasetError(f"dataset {root} failed verification ({len(problems)} problem(s)):\n  "
                               + "\n  ".join(problems))
    else:
        warnings.warn(f"dataset {root} loaded with verify=False: checksums were not checked", UserWarning,
                      stacklevel=2)
    return FaultDataset(root, split, manifest)


class FaultDataset:
    """One split of a fault dataset: its episodes table and per-sample arrays, read from the Parquet parts.

    ``root``: dataset folder; ``split``: the split; ``manifest``: the parsed ``manifest.json``; ``channels``:
    the measured channel names stored, in file order; ``sample_period_s``: time between samples [s].
    """

    def __init__(self, root: str | Path, split: str, manifest: dict[str, Any]) -> None:
        self.root = Path(root)
        self.split = split
        self.manifest = manifest
        for log in _OPEN_LOGS:
            log.append((self.root, split))
        self._files: dict[str, list[str]] = {kind: [] for kind in store.DATA_KINDS}
        for rec in store.manifest_files(manifest):
            where = store.split_of(rec.path)
            if where is not None and where[1] == split:
                self._files[where[0]].append(rec.path)
        for paths in self._files.values():
            paths.sort()
        for kind in ("episodes", "samples"):
            if not self._files[kind]:
                raise DatasetError(f"{store.MANIFEST_NAME}: split {split!r} has no {kind} files "
                                   f"({kind}/split={split}/)")
        self.channels: tuple[str, ...] = self._value_columns("samples", _SAMPLE_LABEL_COLUMNS)
        self._episodes: pa.Table | None = None
        self._true_channels: tuple[str, ...] | None = None
        self._sample_counts: np.ndarray | None = None
        self._sample_period_s: float | None = None
        self._datasets: dict[str, pads.Dataset] = {}
        self._parts: dict[str, dict[int, str]] = {}
        self._episodes_in_files: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        self._part_cache: tuple[tuple, pa.Table, np.ndarray] | None = None

    def __repr__(self) -> str:
        return (f"FaultDataset(root={str(self.root)!r}, split={self.split!r}, episodes={len(self)}, "
                f"channels={len(self.channels)})")

    # --- metadata ------------------------------------------------------------------------------

    def _value_columns(self, kind: str, index_columns: Sequence[str]) -> tuple[str, ...]:
        """Floating-point columns of the ``kind`` files that are not in ``index_columns``, in file order
        (`DatasetError` if the files of the split disagree)."""
        names: tuple[str, ...] | None = None
        for relative in self._files[kind]:
            try:
                schema = pq.read_schema(self.root / relative)
            except (OSError, pa.ArrowException) as exc:
                raise DatasetError(f"{relative}: not a readable Parquet file ({exc})") from None
            these = tuple(f.name for f in schema if f.name not in index_columns and pa.types.is_floating(f.type))
            missing = [c for c in index_columns if c not in schema.names]
            if missing:
                raise DatasetError(f"{relative}: missing column(s) {', '.join(missing)}")
            if names is None:
                names = these
            elif these != names:
                raise DatasetError(f"{relative}: channels {list(these)} differ from the split's {list(names)}")
        return names or ()

    @property
    def manifest_sha256(self) -> str:
        """SHA-256 of the dataset's ``manifest.json`` (which holds every file's checksum): the dataset's hash."""
        return hashlib.sha256((self.root / store.MANIFEST_NAME).read_bytes()).hexdigest()

    @property
    def true_channels(self) -> tuple[str, ...]:
        """Names of the true SI channels stored for this split (empty if its true files were skipped)."""
        if self._true_channels is None:
            self._true_channels = self._value_columns("true", _TRUE_INDEX_COLUMNS)
        return self._true_channels

    @property
    def sample_period_s(self) -> float:
        """Time between two samples [s]: the manifest's or the recipe's ``sample_period_s``, else the step
        of ``time_s`` in the first episode."""
        if self._sample_period_s is None:
            self._sample_period_s = self._find_sample_period_s()
        return self._sample_period_s

    def _find_sample_period_s(self) -> float:
        candidates: list[Any] = [self.manifest.get("sample_period_s")]
        recipe = self.manifest.get("recipe")
        if isinstance(recipe, dict):
            candidates.append(recipe.get("sample_period_s"))
            candidates.extend(v.get("sample_period_s") for v in recipe.values() if isinstance(v, dict))
        for value in candidates:
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
                return float(value)
        first = self.episode_ids[0]
        time_s = self.episode(int(first), channels=())["time_s"]
        if time_s.size < 2:
            raise DatasetError(f"{store.MANIFEST_NAME}: no sample_period_s, and episode {first} has < 2 samples")
        return float(time_s[1] - time_s[0])

    @property
    def episodes(self) -> pa.Table:
        """The split's episodes table (one row per episode), sorted by ``episode_id``."""
        if self._episodes is None:
            tables = []
            for relative in self._files["episodes"]:
                try:
                    tables.append(pq.ParquetFile(self.root / relative).read())
                except (OSError, pa.ArrowException) as exc:
                    raise DatasetError(f"{relative}: not a readable Parquet file ({exc})") from None
            try:
                table = pa.concat_tables(tables, promote_options="default")
            except pa.ArrowException as exc:
                raise DatasetError(f"episodes/split={self.split}: the parts' schemas differ ({exc})") from None
            table = table.sort_by("episode_id")
            ids = table.column("episode_id").to_numpy()
            if ids.size > 1 and np.any(ids[1:] == ids[:-1]):
                dup = ids[1:][ids[1:] == ids[:-1]][0]
                raise DatasetError(f"episodes/split={self.split}: episode_id {dup} appears more than once")
            self._episodes = table
        return self._episodes

    @property
    def episode_ids(self) -> np.ndarray:
        """The split's episode ids (int64), ascending."""
        return self.episodes.column("episode_id").to_numpy().astype(np.int64, copy=False)

    def __len__(self) -> int:
        return self.episodes.num_rows

    def _channels(self, channels: Sequence[str] | None) -> tuple[str, ...]:
        if channels is None:
            return self.channels
        if isinstance(channels, str):
            channels = (channels,)
        unknown = [c for c in channels if c not in self.channels]
        if unknown:
            raise ValueError(f"channel(s) {unknown} not stored; this dataset has {list(self.channels)}")
        return tuple(channels)

    # --- one episode ---------------------------------------------------------------------------

    def _dataset(self, kind: str) -> pads.Dataset:
        if kind not in self._datasets:
            if not self._files[kind]:
                raise DatasetError(f"{kind}/split={self.split}: this dataset stores no {kind} files")
            self._datasets[kind] = pads.dataset([str(self.root / p) for p in self._files[kind]], format="parquet")
        return self._datasets[kind]

    def _file_episodes(self, kind: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per ``kind`` file: the episode ids it holds (int64, ascending) and their row counts, each file's
        ``episode_id`` column read once."""
        if kind not in self._episodes_in_files:
            out = {}
            for relative in self._files[kind]:
                try:
                    ep = pq.ParquetFile(self.root / relative).read(columns=["episode_id"]).column(0).to_numpy()
                except (OSError, pa.ArrowException) as exc:
                    raise DatasetError(f"{relative}: not readable ({exc})") from None
                out[relative] = np.unique(ep.astype(np.int64), return_counts=True)
            self._episodes_in_files[kind] = out
        return self._episodes_in_files[kind]

    def _part_of(self, kind: str, episode_id: int) -> str | None:
        """The ``kind`` file holding ``episode_id`` (None if none does), from an index of every file's episode
        ids read once; `DatasetError` naming both files if an episode is in two."""
        if kind not in self._parts:
            if not self._files[kind]:
                raise DatasetError(f"{kind}/split={self.split}: this dataset stores no {kind} files")
            index: dict[int, str] = {}
            for relative, (episodes, _) in self._file_episodes(kind).items():
                for found in episodes.tolist():
                    if found in index:
                        raise DatasetError(f"{relative}: episode {found} also has rows in {index[found]}")
                    index[found] = relative
            self._parts[kind] = index
        return self._parts[kind].get(int(episode_id))

    def _read_episode(self, kind: str, episode_id: int, columns: Sequence[str]) -> pa.Table:
        """The rows of one episode, in sample order. The file that holds it is read whole and kept (sorted by
        episode and sample), so that reading the episodes of a split in order reads each file once."""
        columns = list(dict.fromkeys(["sample", *columns]))
        relative = self._part_of(kind, episode_id)
        if relative is None:
            return self._dataset(kind).schema.empty_table().select(columns)
        key = (kind, relative, tuple(columns))
        if self._part_cache is None or self._part_cache[0] != key:
            try:
                table = pq.ParquetFile(self.root / relative).read(columns=["episode_id", *columns])
            except (OSError, pa.ArrowException) as exc:
                raise DatasetError(f"{relative}: not readable ({exc})") from None
            table = table.take(pc.sort_indices(table, sort_keys=[("episode_id", "ascending"), ("sample", "ascending")]))
            self._part_cache = (key, table, table.column("episode_id").to_numpy().astype(np.int64))
        _, table, ep = self._part_cache
        a, b = np.searchsorted(ep, episode_id, side="left"), np.searchsorted(ep, episode_id, side="right")
        return table.slice(int(a), int(b - a)).select(columns)

    def episode(self, episode_id: int, channels: Sequence[str] | None = None,
                true: bool = False) -> dict[str, Any]:
        """The samples of one episode as numpy arrays, in sample order.

        Keys: ``sample`` (int64 index k), ``time_s`` [s], ``X`` (n_samples, n_channels) float64 in the order of
        ``channels`` (default: every stored channel) in their SI units, ``class_id`` int64, ``fault_active``
        bool, ``severity`` (0-1), ``severity_si`` (in the episode's ``severity_unit``); with ``true=True`` also
        ``true``: a dict of every true SI channel. `KeyError` for an episode id not in the split.
        """
        episode_id = int(episode_id)
        names = self._channels(channels)
        ids = self.episode_ids
        pos = int(np.searchsorted(ids, episode_id))
        if pos >= ids.size or ids[pos] != episode_id:
            raise KeyError(f"episode {episode_id} is not in split {self.split!r}")
        n_samples = int(self.sample_counts[pos])
        table = self._read_episode("samples", episode_id, ["time_s", *names, "class_id", "fault_active",
                                                            "severity", "severity_si"])
        sample = table.column("sample").to_numpy().astype(np.int64)
        self._check_samples(f"samples/split={self.split}", episode_id, sample, n_samples)
        X = np.empty((table.num_rows, len(names)), dtype=np.float64)
        for j, name in enumerate(names):
            X[:, j] = table.column(name).to_numpy()
        out: dict[str, Any] = {
            "sample": sample,
            "time_s": table.column("time_s").to_numpy().astype(np.float64),
            "X": X,
            "class_id": table.column("class_id").to_numpy().astype(np.int64),
            "fault_active": table.column("fault_active").to_numpy().astype(bool),
            "severity": table.column("severity").to_numpy().astype(np.float64),
            "severity_si": table.column("severity_si").to_numpy().astype(np.float64),
        }
        if true:
            true_names = self.true_channels
            ttable = self._read_episode("true", episode_id, true_names)
            self._check_samples(f"true/split={self.split}", episode_id,
                                ttable.column("sample").to_numpy().astype(np.int64), n_samples)
            out["true"] = {name: ttable.column(name).to_numpy().astype(np.float64) for name in true_names}
        return out

    @staticmethod
    def _check_samples(where: str, episode_id: int, sample: np.ndarray, n_samples: int) -> None:
        """`DatasetError` unless ``sample`` is exactly 0, 1, ..., n_samples - 1."""
        if sample.size != n_samples:
            raise DatasetError(f"{where}: episode {episode_id} has {sample.size} rows here, {n_samples} in "
                               f"samples/split=... (split across parts, or the parts disagree)")
        if not np.array_equal(sample, np.arange(n_samples)):
            raise DatasetError(f"{where}: episode {episode_id}: sample indices are not 0..{n_samples - 1}")

    # --- every episode -------------------------------------------------------------------------

    @property
    def sample_counts(self) -> np.ndarray:
        """Number of stored samples of each episode (int64, in `episode_ids` order), counted in the samples
        files; `DatasetError` if an episode has none or a samples file holds an episode not in the split."""
        if self._sample_counts is None:
            ids = self.episode_ids
            counts = np.zeros(ids.size, dtype=np.int64)
            for relative, (found, n) in self._file_episodes("samples").items():
                pos = np.searchsorted(ids, found)
                unknown = (pos >= ids.size) | (ids[np.minimum(pos, ids.size - 1)] != found)
                if unknown.any():
                    raise DatasetError(f"{relative}: samples of episode(s) {found[unknown][:10].tolist()} that have "
                                       f"no row in episodes/split={self.split}")
                counts[pos] += n
            if not counts.all():
                raise DatasetError(f"samples/split={self.split}: no samples for episode(s) "
                                   f"{ids[counts == 0][:10].tolist()}")
            self._sample_counts = counts
        return self._sample_counts

    def _iter_episodes(self, names: Sequence[str]) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """``(position in episode_ids, X float64 (n, C), class_id int64 (n,))`` of every episode, shard by shard;
        each episode checked complete (samples 0..n - 1, all in one part) and seen once."""
        ids = self.episode_ids
        n_samples = self.sample_counts
        seen = np.zeros(ids.size, dtype=bool)
        for relative in self._files["samples"]:
            try:
                table = pq.ParquetFile(self.root / relative).read(columns=["episode_id", "sample", *names,
                                                                           "class_id"])
            except (OSError, pa.ArrowException) as exc:
                raise DatasetError(f"{relative}: not readable ({exc})") from None
            if table.num_rows == 0:
                continue
            ep = table.column("episode_id").to_numpy().astype(np.int64)
            sample = table.column("sample").to_numpy().astype(np.int64)
            order = np.lexsort((sample, ep))
            ep, sample = ep[order], sample[order]
            X = np.empty((table.num_rows, len(names)), dtype=np.float64)
            for j, name in enumerate(names):
                X[:, j] = table.column(name).to_numpy()[order]
            cls = table.column("class_id").to_numpy().astype(np.int64)[order]
            bounds = np.flatnonzero(np.diff(ep)) + 1
            starts = np.concatenate(([0], bounds)).astype(np.int64)
            stops = np.concatenate((bounds, [ep.size])).astype(np.int64)
            for a, b in zip(starts, stops, strict=True):
                episode_id = int(ep[a])
                pos = int(np.searchsorted(ids, episode_id))
                if seen[pos]:
                    raise DatasetError(f"{relative}: episode {episode_id} also has samples in another part")
                seen[pos] = True
                self._check_samples(relative, episode_id, sample[a:b], int(n_samples[pos]))
                yield pos, X[a:b], cls[a:b]

    def _all_samples(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every sample of the split in episode-id order: X float32 (N, C), class_id int64 (N,), and the
        episode offsets (n_episodes + 1,) so that episode i is rows ``offsets[i]:offsets[i + 1]``."""
        offsets = np.concatenate(([0], np.cumsum(self.sample_counts))).astype(np.int64)
        X = np.empty((int(offsets[-1]), len(names)), dtype=np.float32)
        y = np.empty(int(offsets[-1]), dtype=np.int64)
        for pos, X_ep, cls in self._iter_episodes(names):
            X[offsets[pos]:offsets[pos + 1]] = X_ep
            y[offsets[pos]:offsets[pos + 1]] = cls
        return X, y, offsets

    def windows(self, length: int, stride: int, channels: Sequence[str] | None = None) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
        """Causal windows over every episode of the split, in episode-id order.

        Returns ``X`` float32 (n_windows, length, n_channels) in the channels' SI units and ``y`` int64
        (n_windows,): the ``class_id`` of each window's last sample. In an episode of n samples the windows end
        at sample indices length - 1, length - 1 + stride, ... <= n - 1; no window crosses two episodes, and an
        episode shorter than ``length`` gives none.
        """
        length, stride = _positive_int("length", length), _positive_int("stride", stride)
        names = self._channels(channels)
        n_samples = self.sample_counts
        counts = np.where(n_samples >= length, (n_samples - length) // stride + 1, 0)
        offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
        X = np.empty((int(offsets[-1]), length, len(names)), dtype=np.float32)
        y = np.empty(int(offsets[-1]), dtype=np.int64)
        for pos, X_ep, cls in self._iter_episodes(names):
            if counts[pos] == 0:
                continue
            view = np.lib.stride_tricks.sliding_window_view(X_ep, length, axis=0)[::stride]  # (n_w, C, length)
            X[offsets[pos]:offsets[pos + 1]] = view.transpose(0, 2, 1)
            y[offsets[pos]:offsets[pos + 1]] = cls[length - 1::stride]
        return X, y

    def torch(self, window_length: int | None = None, stride: int = 1,
              channels: Sequence[str] | None = None) -> Any:
        """The split as a ``torch.utils.data.Dataset``, held in memory as float32.

        Without ``window_length``: one item per episode, ``(X, y)`` with X float32 (n_samples, n_channels) and
        y int64 (n_samples,) the per-sample class. With it: one item per causal window as in `windows`, X
        float32 (window_length, n_channels) and y an int64 scalar (class of the window's last sample).
        Needs PyTorch (the ``rl`` extra, or ``pip install torch``).
        """
        try:
            import torch  # noqa: F401
        except ImportError as exc:
            raise ImportError("FaultDataset.torch needs PyTorch: pip install 'ema-env[rl]' (or pip install "
                              "torch)") from exc
        names = self._channels(channels)
        X, y, offsets = self._all_samples(names)
        if window_length is None:
            return _torch_class()(X, y, offsets, None)
        length, stride = _positive_int("window_length", window_length), _positive_int("stride", stride)
        starts = [np.arange(offsets[i], offsets[i + 1] - length + 1, stride, dtype=np.int64)
                  for i in range(offsets.size - 1)]
        window_starts = np.concatenate(starts) if starts else np.empty(0, dtype=np.int64)
        return _torch_class()(X, y, window_starts, length)


def _positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


_TORCH_CLASS_NAME = "TorchFaultDataset"


def _torch_class() -> type:
    """The ``torch.utils.data.Dataset`` subclass behind `FaultDataset.torch`, built on first use (so that this
    module imports without PyTorch) and kept as a module attribute (so that DataLoader workers can pickle it)."""
    cls = globals().get(_TORCH_CLASS_NAME)
    if cls is not None:
        return cls
    import torch
    from torch.utils.data import Dataset

    class TorchFaultDataset(Dataset):
        """Items of a split held in memory: whole episodes (``length`` None; ``index`` = episode offsets) or
        windows of ``length`` samples (``index`` = first row of each window)."""

        def __init__(self, X: np.ndarray, y: np.ndarray, index: np.ndarray, length: int | None) -> None:
            self.X, self.y, self.index, self.length = X, y, index, length

        def __len__(self) -> int:
            return int(self.index.size - 1) if self.length is None else int(self.index.size)

        def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
            n = len(self)
            if not -n <= i < n:
                raise IndexError(f"item {i} out of range for {n} items")
            i %= n
            if self.length is None:
                a, b = int(self.index[i]), int(self.index[i + 1])
                return torch.from_numpy(self.X[a:b]), torch.from_numpy(self.y[a:b])
            a = int(self.index[i])
            b = a + self.length
            return torch.from_numpy(self.X[a:b]), torch.tensor(self.y[b - 1], dtype=torch.int64)

    TorchFaultDataset.__module__ = __name__
    TorchFaultDataset.__qualname__ = _TORCH_CLASS_NAME
    globals()[_TORCH_CLASS_NAME] = TorchFaultDataset
    return TorchFaultDataset


def __getattr__(name: str) -> Any:
    """Build `TorchFaultDataset` on first access (e.g. when a DataLoader worker unpickles it)."""
    if name == _TORCH_CLASS_NAME:
        return _torch_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
