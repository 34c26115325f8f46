"""One sealed :class:`torchrl.checkpoint.Checkpoint` folder: how its parts are stored, written and checked.

Both a run's checkpoints (:mod:`torchrl_esr.runs.checkpoint`) and its ``pretrained.pt``
(:mod:`torchrl_esr.runs.pretrained`) are such folders: torchrl's ``manifest.json`` (with our
``metadata``, its ``format`` first), one ``components/<...>/state.pt`` per object, and
``checksums.json`` (:func:`torchrl_esr.files.seal`).

Nothing is unpickled: every part is a :func:`torch.save` file of tensors and plain values,
read back with ``weights_only=True`` (and checked so at save); a file holding anything else is
refused. torchrl's own default adapters would pickle (``torch.save`` of whole objects, replay
buffers' ``dumps`` with ``prefetch.pkl``), hence the two adapters here:

- :class:`StateDictAdapter`: a ``state_dict`` (modules, optimisers, the global RNGs);
- :class:`ReplayBufferAdapter`: a replay buffer's filled rows (the first ``len(buffer)`` rows,
  where every torchrl writer starts, not its capacity), its writer's and sampler's
  ``state_dict`` and its own RNG state if it has one.

Every file holds CPU tensors, whatever device the run trained on, and is read onto the CPU
(``map_location="cpu"``) and copied into the objects where they live, so a run started on a GPU
resumes on a CPU and the other way round; the global RNGs' state (:class:`PortableRNGState`)
restores a GPU's generators only where there is one.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.checkpoint import Checkpoint, CheckpointAdapter, CheckpointError, GlobalRNGState

from torchrl_esr.files import SealError, seal, verify

__all__ = ["PortableRNGState", "components", "problem", "read_metadata", "write_sealed"]

_MANIFEST = "manifest.json"
_STATE_FILE = "state.pt"


def components(
    *,
    modules: Mapping[str, Any] | None = None,
    optimizers: Mapping[str, Any] | None = None,
    buffers: Mapping[str, Any] | None = None,
    states: Mapping[str, Any] | None = None,
    rng: bool = False,
) -> Checkpoint:
    """A torchrl ``Checkpoint`` of ``module-<name>``, ``optimizer-<name>`` and ``buffer-<name>``
    components, ``states`` (name -> any other object with a ``state_dict``) under their own
    names, and ``rng`` (the process-global RNGs) with ``rng``."""
    checkpoint = Checkpoint()
    by_state_dict = StateDictAdapter()
    for name, module in (modules or {}).items():
        checkpoint.register(f"module-{name}", module, adapter=by_state_dict)
    for name, optimizer in (optimizers or {}).items():
        checkpoint.register(f"optimizer-{name}", optimizer, adapter=by_state_dict)
    for name, buffer in (buffers or {}).items():
        checkpoint.register(f"buffer-{name}", buffer, adapter=ReplayBufferAdapter())
    for name, state in (states or {}).items():
        checkpoint.register(name, state, adapter=by_state_dict)
    if rng:
        checkpoint.register("rng", PortableRNGState(), adapter=by_state_dict)
    return checkpoint


class PortableRNGState(GlobalRNGState):
    """torchrl's ``GlobalRNGState``, whose CUDA generators' state is restored where CUDA is there and
    skipped where it is not (a run resumed on a CPU from a GPU's checkpoint; its CPU, NumPy and Python
    generators are restored as ever)."""

    def load_state_dict(self, state_dict: Mapping[str, Any]) -> None:
        import torch.cuda

        if "torch_cuda" in state_dict and not torch.cuda.is_available():
            state_dict = {key: value for key, value in state_dict.items() if key != "torch_cuda"}
        super().load_state_dict(state_dict)


def write_sealed(checkpoint: Checkpoint, path: Path, *, metadata: Mapping[str, Any]) -> Path:
    """Save ``checkpoint`` into the hidden ``.<name>.unsealed`` beside ``path``, then seal it as ``path``.

    ``metadata`` (JSON-able, with a ``format``) goes to the manifest. A process killed before
    the seal's rename leaves only the hidden folder; nothing is ever half-written at ``path``.
    """
    unsealed = checkpoint.save(path.with_name(f".{path.name}.unsealed"), metadata=dict(metadata))
    return seal(unsealed, path)


def read_metadata(path: Path, format: str) -> dict:
    """The manifest ``metadata`` of the folder ``path``; raises :class:`CheckpointError` unless it
    is of ``format``."""
    try:
        metadata = Checkpoint.manifest(path)["metadata"]
    except (CheckpointError, OSError) as error:
        raise CheckpointError(f"{path / _MANIFEST} is missing or unreadable ({error})") from error
    found = metadata.get("format")
    if found != format:
        raise CheckpointError(
            f"{path / _MANIFEST} has format {found!r}, not {format!r}: another program or an older "
            "torchrl_esr wrote it"
        )
    return metadata


def problem(path: Path, format: str) -> str | None:
    """Why the sealed folder ``path`` of ``format`` cannot be loaded (unreadable, of another format,
    a file missing or of another size or sha256), or ``None``."""
    try:
        read_metadata(path, format)
        verify(path)
    except (CheckpointError, SealError) as error:
        return str(error)
    return None


class StateDictAdapter(CheckpointAdapter):
    """``state_dict`` / ``load_state_dict`` through one tensor-only :func:`torch.save` file."""

    adapter_id = "torchrl_esr.state_dict"

    def save(self, component: Any, path: Path, *, args: tuple, kwargs: Mapping) -> None:
        _save_plain(component.state_dict(*args, **kwargs), path)

    def load(
        self,
        component: Any,
        path: Path,
        *,
        map_location: Any,
        tensor_load_kwargs: Mapping,
        args: tuple,
        kwargs: Mapping,
    ) -> None:
        component.load_state_dict(_load_plain(path / _STATE_FILE), *args, **kwargs)


class ReplayBufferAdapter(CheckpointAdapter):
    """A replay buffer's filled rows, writer and sampler state and RNG in one tensor-only file."""

    adapter_id = "torchrl_esr.replay_buffer"

    def save(self, component: Any, path: Path, *, args: tuple, kwargs: Mapping) -> None:
        storage = component.storage
        filled = len(storage)
        rows = storage[:filled].clone() if filled else None  # a clone: a slice would save the whole capacity
        rng = getattr(component, "_rng", None)  # where torchrl keeps a buffer's own generator
        state = {
            "filled": filled,
            "rows": rows.to_dict() if isinstance(rows, TensorDictBase) else rows,
            "writer": component.writer.state_dict(),
            "sampler": component.sampler.state_dict(),
            "rng": None if rng is None else {"state": rng.get_state(), "device": str(rng.device)},
        }
        _save_plain(state, path)

    def load(
        self,
        component: Any,
        path: Path,
        *,
        map_location: Any,
        tensor_load_kwargs: Mapping,
        args: tuple,
        kwargs: Mapping,
    ) -> None:
        state = _load_plain(path / _STATE_FILE, mmap=True)
        filled, rows = state["filled"], state["rows"]
        capacity = component.storage.max_size
        if filled > capacity:
            raise CheckpointError(
                f"the checkpoint holds {filled} rows of this buffer, which has room for {capacity} "
                "(the buffer size differs from the run's)"
            )
        component.empty()
        if filled:
            rows = TensorDict(rows, batch_size=[filled]) if isinstance(rows, dict) else rows
            component.storage.set(slice(0, filled), rows)  # copies: the buffer does not map the checkpoint
        component.writer.load_state_dict(state["writer"])
        component.sampler.load_state_dict(state["sampler"])
        if state["rng"] is not None:
            generator = torch.Generator(device=state["rng"]["device"])
            generator.set_state(state["rng"]["state"])
            component.set_rng(generator)


def _on_cpu(value: Any) -> Any:
    """``value`` with every tensor in it on the CPU; ``value`` itself where they all are already."""
    if isinstance(value, torch.Tensor):
        return value.cpu()
    if isinstance(value, Mapping):
        moved = {key: _on_cpu(item) for key, item in value.items()}
        if all(moved[key] is item for key, item in value.items()):
            return value
        copy = type(value)(moved)
        copy.__dict__.update(getattr(value, "__dict__", {}))  # a state dict's _metadata
        return copy
    if type(value) in (list, tuple):
        moved = [_on_cpu(item) for item in value]
        return value if all(a is b for a, b in zip(moved, value)) else type(value)(moved)
    return value


def _save_plain(value: Any, folder: Path) -> None:
    """``torch.save`` ``value``, its tensors on the CPU, to ``folder/state.pt``; raises unless it reads back
    with ``weights_only``."""
    folder.mkdir(parents=True, exist_ok=True)
    torch.save(_on_cpu(value), folder / _STATE_FILE)
    _load_plain(folder / _STATE_FILE, mmap=True)  # mmap: only the structure is read


def _load_plain(file: Path, *, mmap: bool = False) -> Any:
    try:
        return torch.load(file, map_location="cpu", weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as error:
        raise CheckpointError(
            f"{file} holds objects other than tensors and plain values; it is refused, since loading it could run code"
        ) from error
