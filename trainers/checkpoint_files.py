"""Which checkpoint a run may continue from: a TorchRL checkpoint directory whose manifest this
version reads, every file it lists present and whole, and no pickle that would run code.

TorchRL publishes a checkpoint only once it is written (a staging folder renamed into place), so
a write killed halfway leaves no checkpoint; a file cut short afterwards (a full disk, a partial
copy) or a crafted one is what :func:`check_checkpoint` catches before anything is restored.
Tensors are memory-mapped files whose size the folder's ``meta.json`` fixes; the one pickle of a
replay buffer's checkpoint (its prefetch queue), and any other file that is neither JSON nor a
tensor, is read with no global allowed first, the way Python's documentation restricts an
unpickler, so a pickle that would call anything is refused unread; every JSON file must parse.

Examples:
    >>> from pathlib import Path
    >>> newest_complete_checkpoint(Path("/nonexistent"))
    (None, [])
"""

from __future__ import annotations

import io
import json
import math
import pickle
from pathlib import Path

import torch
from torchrl.checkpoint import Checkpoint, CheckpointError

DATA_SUFFIXES = (".json", ".memmap")
"""The files a checkpoint holds as plain data; every other file must unpickle without code."""

PREFIX = "checkpoint-"
"""The name of each checkpoint folder a run writes: ``checkpoint-<frames, 12 digits>``."""


class CheckpointFileError(ValueError):
    """A checkpoint that cannot be resumed from; the message names the file and why.

    Examples:
        >>> issubclass(CheckpointFileError, ValueError)
        True
    """


def check_checkpoint(path: str | Path) -> None:
    """Raise :class:`CheckpointFileError` unless ``path`` is a checkpoint folder this version
    can restore: its manifest readable and of this format version, every file it lists there,
    each memory-mapped tensor of the size its ``meta.json`` records, every pickle free of code.

    Examples:
        >>> try:
        ...     check_checkpoint("/nonexistent/checkpoint-000000000010")
        ... except CheckpointFileError as error:
        ...     print(error)
        /nonexistent/checkpoint-000000000010 does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointFileError(f"{path} does not exist.")
    try:
        manifest = Checkpoint.manifest(path)
        records = [(path / r["path"], list(r["files"])) for r in manifest["components"].values()]
    except (CheckpointError, OSError, ValueError, KeyError, TypeError) as error:
        raise CheckpointFileError(
            f"{path} is not a checkpoint this version reads: {error}"
        ) from None
    if not path.is_dir():
        raise CheckpointFileError(
            f"{path} is a checkpoint archive; runs resume from checkpoint folders."
        )
    for root, files in records:
        for name in files:
            if not (root / name).is_file():
                raise CheckpointFileError(f"{path} is incomplete: {root / name} is missing.")
        for meta in root.rglob("meta.json"):
            _check_tensor_files(path, meta)
        for file in root.rglob("*"):
            if file.is_file() and file.suffix == ".json":
                _check_json(path, file)  # the saved config, a state's structure, metadata
            elif file.is_file() and file.suffix not in DATA_SUFFIXES:
                _check_no_code(path, file)  # a pickle (prefetch.pkl, other.pickle), or junk


def set_aside(checkpoint: Path) -> Path:
    """Rename a checkpoint that failed :func:`check_checkpoint` to ``damaged-<name>``, out of
    the rotation (its newer step would otherwise outrank, and prune, the run's next saves).

    Examples:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp()) / "checkpoint-000000000010"
        >>> folder.mkdir()
        >>> set_aside(folder).name
        'damaged-checkpoint-000000000010'
    """
    target = checkpoint.with_name(f"damaged-{checkpoint.name}")
    checkpoint.rename(target)
    return target


def newest_complete_checkpoint(directory: Path) -> tuple[Path | None, list[str]]:
    """The newest checkpoint under ``directory`` that :func:`check_checkpoint` passes (None if
    there is none), and why each newer one was passed over.

    Examples:
        >>> import tempfile
        >>> directory = Path(tempfile.mkdtemp())
        >>> (directory / "checkpoint-000000000020").mkdir()  # no manifest: passed over
        >>> path, skipped = newest_complete_checkpoint(directory)
        >>> path, len(skipped), "not a checkpoint this version reads" in skipped[0]
        (None, 1, True)
    """
    skipped = []
    if not directory.is_dir():
        return None, skipped
    candidates = [
        p
        for p in directory.iterdir()
        if p.name.startswith(PREFIX) and p.name[len(PREFIX) :].isdigit()
    ]
    for candidate in sorted(candidates, key=lambda p: int(p.name[len(PREFIX) :]), reverse=True):
        try:
            check_checkpoint(candidate)
        except CheckpointFileError as error:
            skipped.append(str(error))
            continue
        return candidate, skipped
    return None, skipped


def _check_tensor_files(checkpoint: Path, meta: Path) -> None:
    """Each ``<name>.memmap`` beside ``meta`` holds the bytes its shape and dtype take."""
    try:
        entries = json.loads(meta.read_text())
    except (OSError, ValueError) as error:
        raise CheckpointFileError(
            f"{checkpoint} is incomplete: {meta} is unreadable ({error})."
        ) from None
    for name, entry in entries.items():
        if not isinstance(entry, dict) or "shape" not in entry or "dtype" not in entry:
            continue
        file = meta.parent / f"{name}.memmap"
        if not file.is_file():
            continue  # a tensor kept in the folder's other files, or none (empty)
        dtype = getattr(torch, str(entry["dtype"]).removeprefix("torch."), None)
        if not isinstance(dtype, torch.dtype):
            raise CheckpointFileError(f"{checkpoint}: {meta} names an unknown dtype.")
        expected = math.prod(entry["shape"]) * dtype.itemsize
        size = file.stat().st_size
        if size != expected:
            raise CheckpointFileError(
                f"{checkpoint} is incomplete: {file} holds {size} bytes where its shape "
                f"{entry['shape']} takes {expected}."
            )


def _check_json(checkpoint: Path, file: Path) -> None:
    """``file`` reads as JSON."""
    try:
        json.loads(file.read_text())
    except (OSError, ValueError) as error:
        raise CheckpointFileError(
            f"{checkpoint} is incomplete: {file} is not JSON ({error})."
        ) from None


class _NoGlobals(pickle.Unpickler):
    """An unpickler that refuses every class and function: plain data only."""

    def find_class(self, module: str, name: str):
        raise pickle.UnpicklingError(f"it needs {module}.{name}")


def _check_no_code(checkpoint: Path, file: Path) -> None:
    try:
        _NoGlobals(io.BytesIO(file.read_bytes())).load()
    except Exception as error:
        raise CheckpointFileError(
            f"{checkpoint}: {file} is a pickle that is not plain data ({error}); "
            "it was refused without being loaded."
        ) from None
