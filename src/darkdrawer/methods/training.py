"""Training machinery shared by the methods: deterministic torch settings, a supervised fit
loop with early stopping, and the dataset identity a checkpoint records.

The fit loop (used by the paper's f1 and f2) runs Adam, keeps the weights of the epoch with the
lowest validation loss and stops when it has not improved for ``patience`` epochs. Same seed,
same threads, same data: identical weights.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import torch
from torch import nn

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.devices import check_device
from darkdrawer.methods.networks import module_device
from darkdrawer.methods.protocol import train_object_ids
from darkdrawer.progress import progress_bar

_DEVICE: contextvars.ContextVar[str] = contextvars.ContextVar("darkdrawer_torch_device",
                                                              default="cpu")


def resolve_device(device: str = "auto") -> torch.device:
    """The torch device for ``device``; ValueError for cuda where torch sees none."""
    check_device(device)
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device cuda asked for, but torch sees no CUDA device here (a CPU "
                         "build of torch, or no GPU driver)")
    cuda = device == "cuda" or (device == "auto" and torch.cuda.is_available())
    return torch.device("cuda" if cuda else "cpu")


def current_device() -> torch.device:
    """The device training runs on inside torch_settings (cpu outside)."""
    return torch.device(_DEVICE.get())


def _deterministic(mode: bool) -> None:
    """torch.use_deterministic_algorithms(mode), without importing TorchInductor to set its
    flag too where it is not loaded: 2 s of every training process (measured), and darkdrawer
    compiles nothing, so only eager kernels read the flag."""
    if "torch._inductor.config" in sys.modules:
        torch.use_deterministic_algorithms(mode)
    else:
        torch._C._set_deterministic_algorithms(mode)


@contextlib.contextmanager
def torch_settings(threads: int, device: str | None = None) -> Iterator[None]:
    """Use ``threads`` torch threads, deterministic algorithms and, when given, ``device``
    (DEVICES; None keeps the enclosing block's) inside the block.

    Deterministic mode would also fill every new tensor with NaN (a guard against reading
    memory never written); no result depends on that, and on f1 it cost 15 % of a step, so off.
    """
    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    old_fill = torch.utils.deterministic.fill_uninitialized_memory
    token = _DEVICE.set(resolve_device(device).type) if device is not None else None
    if current_device().type == "cuda":  # deterministic cuBLAS needs this workspace setting
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        torch.backends.cudnn.benchmark = False
    torch.set_num_threads(threads)
    _deterministic(True)
    torch.utils.deterministic.fill_uninitialized_memory = False
    try:
        yield
    finally:
        torch.set_num_threads(old_threads)
        _deterministic(old_det)
        torch.utils.deterministic.fill_uninitialized_memory = old_fill
        if token is not None:
            _DEVICE.reset(token)


def fit(model: nn.Module, x_train: torch.Tensor, y_train: torch.Tensor, x_val: torch.Tensor,
         y_val: torch.Tensor, *, loss_fn: Callable, prepare: Callable, epochs: int,
         batch_size: int, patience: int, seed: int, lr: float, desc: str, progress: bool,
        accuracy: bool, eval_batch_size: int = 512) -> dict[str, Any]:
    """Adam on mini-batches, validation after every epoch, best weights kept; the history.

    ``prepare`` maps a batch of inputs to the network's; ``accuracy`` records class accuracy.
    """
    device = current_device()
    model.to(device)
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(model.parameters(), lr=lr, foreach=True)  # same bits, fewer calls
    hist: dict[str, Any] = {"train_loss": [], "val_loss": [], "epoch_seconds": []}
    if accuracy:
        hist.update(train_acc=[], val_acc=[])
    best, best_state, best_epoch, stale = float("inf"), None, 0, 0
    n = len(x_train)
    bar = progress_bar(range(epochs), desc=desc, enabled=progress, unit="epoch")
    for epoch in bar:
        start = time.perf_counter()
        model.train()
        order = torch.randperm(n, generator=gen)
        loss_sum, correct = 0.0, 0
        for i in range(0, n, batch_size):
            batch = order[i:i + batch_size]
            target = y_train[batch].to(device)
            out = model(prepare(x_train[batch].to(device)))
            loss = loss_fn(out, target)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            loss_sum += loss.item() * len(batch)
            if accuracy:
                correct += int((out.argmax(1) == target).sum())
        val_loss, val_correct = _evaluate(model, x_val, y_val, loss_fn=loss_fn, prepare=prepare,
                                          batch_size=eval_batch_size)
        hist["train_loss"].append(loss_sum / n)
        hist["val_loss"].append(val_loss)
        if accuracy:
            hist["train_acc"].append(correct / n)
            hist["val_acc"].append(val_correct / max(len(x_val), 1))
        hist["epoch_seconds"].append(time.perf_counter() - start)
        if val_loss < best:
            best, best_epoch, stale = val_loss, epoch + 1, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
        bar.set_postfix(train=f"{loss_sum / n:.4g}", val=f"{val_loss:.4g}", best=best_epoch,
                        refresh=False)
        if patience and stale >= patience:
            break
    bar.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    model.cpu().eval()  # trained on the device; used and saved from the CPU
    hist.update(best_epoch=best_epoch, best_val_loss=best, epochs_run=len(hist["train_loss"]),
                stopped_early=len(hist["train_loss"]) < epochs,
                seconds=float(sum(hist["epoch_seconds"])))
    return hist


@torch.no_grad()
def _evaluate(model: nn.Module, x: torch.Tensor, y: torch.Tensor, *, loss_fn: Callable,
              prepare: Callable, batch_size: int) -> tuple[float, int]:
    model.eval()
    device = module_device(model)
    loss_sum, correct = 0.0, 0
    for i in range(0, len(x), batch_size):
        out = model(prepare(x[i:i + batch_size].to(device)))
        target = y[i:i + batch_size].to(device)
        loss_sum += float(loss_fn(out, target)) * len(target)
        if target.dtype == torch.int64:
            correct += int((out.argmax(1) == target).sum())
    return (loss_sum / len(x) if len(x) else float("nan")), correct


def checkpoint_meta(data: EpisodeData, record: dict[str, Any] | None = None,
                    **extra: Any) -> dict[str, Any]:
    """What a checkpoint of models trained on ``data`` holds: the dataset's identity, the
    split ``record`` (protocol.split_record) when given, and the training config ``extra``."""
    ids = train_object_ids(data)
    return {
        **(record or {}),
        "object_names": list(data.object_names),
        "object_splits": list(data.object_splits),
        "object_set_hash": data.object_set_hash,
        "sensor_names": list(data.sensor_names),
        "hand_hash": data.hand_hash,
        "scene": data.scene,
        "routine": data.routine,
        "aim": data.aim,
        "f2_classes": [data.object_names[i] for i in ids],
        **extra,
    }
