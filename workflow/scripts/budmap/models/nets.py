"""PyTorch omega classifier and shape regressor, and their training loop.

Architectures are read from the config as layer lists ({dense: width} or {dropout: p}), so the
paper's networks and ours are data, not code. Training is seeded and deterministic on the CPU;
it uses CUDA when present (unless the config says cpu). The best epoch's weights are restored.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

log = logging.getLogger(__name__)

ACTIVATIONS = {"relu": nn.ReLU, "silu": nn.SiLU, "gelu": nn.GELU, "tanh": nn.Tanh}
LOSSES = {"mae": nn.L1Loss, "mse": nn.MSELoss, "smooth_l1": nn.SmoothL1Loss}
NET_KEYS = (
    "layers",
    "activation",
    "learning_rate",
    "weight_decay",
    "batch_size",
    "max_epochs",
    "patience",
    "schedule",
    "loss",
    "resample_ratio",
    "target",
    "clamp_r_nonnegative",
    "monitor",
)


MONITORS = ("auprc", "loss", "none")
"""What a classifier's early stopping watches on the validation split; none: no early stopping,
the whole schedule is run and its last epoch kept (budmap.models.train)."""


def check_settings(settings: Mapping, kind: str) -> None:
    """Reject unknown or malformed network settings before any work starts."""
    unknown = sorted(set(settings) - set(NET_KEYS))
    if unknown:
        raise ValueError(f"unknown {kind} setting(s) {unknown}; known: {list(NET_KEYS)}")
    for spec in settings["layers"]:
        if not (isinstance(spec, Mapping) and len(spec) == 1 and next(iter(spec)) in ("dense", "dropout")):
            raise ValueError(f"{kind} layer {spec!r} must be {{dense: width}} or {{dropout: p}}")
    if settings.get("activation", "relu") not in ACTIVATIONS:
        raise ValueError(f"{kind} activation {settings['activation']!r} not in {list(ACTIVATIONS)}")
    if settings.get("loss", "mae") not in LOSSES:
        raise ValueError(f"{kind} loss {settings['loss']!r} not in {list(LOSSES)}")
    if settings.get("monitor", "auprc") not in MONITORS:
        raise ValueError(f"{kind} monitor {settings['monitor']!r} not in {list(MONITORS)}")
    if settings.get("monitor") != "none" and "patience" not in settings:
        raise ValueError(f"{kind} needs patience (epochs without improvement) to stop early on its monitor")
    if settings.get("schedule", "none") not in ("none", "cosine", "onecycle"):
        raise ValueError(f"{kind} schedule {settings['schedule']!r} not in ['none', 'cosine', 'onecycle']")


def build_mlp(n_in: int, layers: Sequence[Mapping], n_out: int, activation: str = "relu") -> nn.Sequential:
    """Dense layers with the activation after each, dropout where listed, then a linear output."""
    modules: list[nn.Module] = []
    width = n_in
    for spec in layers:
        if "dense" in spec:
            modules += [nn.Linear(width, int(spec["dense"])), ACTIVATIONS[activation]()]
            width = int(spec["dense"])
        else:
            modules.append(nn.Dropout(float(spec["dropout"])))
    modules.append(nn.Linear(width, n_out))
    return nn.Sequential(*modules)


def pick_device(requested: str = "auto") -> torch.device:
    if requested not in ("auto", "cpu", "cuda"):
        raise ValueError(f"device must be auto, cpu or cuda, got {requested!r}")
    if requested == "cuda" and not torch.cuda.is_available():
        raise ValueError("device cuda requested but torch sees no CUDA device")
    if requested == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(requested)


def resample_minority(x: np.ndarray, y: np.ndarray, ratio: float | None, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Oversample the omega rows (with replacement) to `ratio` majority rows per minority row."""
    if ratio is None:
        return x, y
    pos, neg = np.flatnonzero(y == 1), np.flatnonzero(y == 0)
    if len(pos) == 0:
        return x, y  # nothing to oversample (a tiny smoke dataset); train.py flags it
    wanted = int(np.ceil(len(neg) / float(ratio)))
    if wanted <= len(pos):
        return x, y  # already at or above the requested share of the minority
    rng = np.random.default_rng(seed)
    extra = rng.choice(pos, size=wanted - len(pos), replace=True)
    order = np.concatenate([neg, pos, extra])
    return x[order], y[order]


@dataclass
class FitReport:
    """What the training loop did: epochs run, the best epoch, its monitored value, timings."""

    epochs: int = 0
    best_epoch: int = -1
    best_value: float = float("nan")
    seconds: float = 0.0
    device: str = "cpu"
    threads: int = 1
    history: list[float] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "epochs": self.epochs,
            "best_epoch": self.best_epoch,
            "best_value": self.best_value,
            "seconds": self.seconds,
            "device": self.device,
            "threads": self.threads,
        }


def fit(
    model: nn.Module,
    x_train: np.ndarray,
    y_train: np.ndarray,
    score_validation: Callable[[nn.Module], float],
    settings: Mapping,
    seed: int,
    threads: int,
    device: torch.device,
    loss_fn: nn.Module,
    higher_is_better: bool,
    select_best: bool = True,
) -> FitReport:
    """Minibatch Adam(W) with early stopping on `score_validation`; restores the best weights.

    score_validation(model) returns the monitored validation figure (AUPRC or loss) with the model
    already in eval mode; it is called once per epoch. select_best False: no early stopping and
    no restoring, the last epoch's weights are kept (the figure is still recorded each epoch).
    """
    # Determinism on the CPU comes from the seeds and a fixed thread count: the kernels used
    # here (linear, activations, dropout from the seeded generator, Adam) are deterministic there.
    # (torch.use_deterministic_algorithms adds nothing for them and costs a 3 s import.)
    torch.set_num_threads(int(threads))
    torch.manual_seed(seed)
    started = time.perf_counter()
    model.to(device)
    x = torch.as_tensor(x_train, dtype=torch.float32, device=device)
    # class indices for a cross-entropy, values for every other loss
    y = torch.as_tensor(y_train, dtype=torch.long if isinstance(loss_fn, nn.CrossEntropyLoss) else torch.float32,
                        device=device)
    n = len(x)
    batch = int(settings["batch_size"])
    max_epochs = int(settings["max_epochs"])
    patience = int(settings["patience"]) if select_best else max_epochs
    # foreach: the multi-tensor update, the same arithmetic (bitwise the same weights) in fewer calls
    optimiser = torch.optim.AdamW(
        model.parameters(), lr=float(settings["learning_rate"]), weight_decay=float(settings.get("weight_decay", 0.0)),
        foreach=True,
    )
    steps_per_epoch = (n + batch - 1) // batch
    schedule = settings.get("schedule", "none")
    scheduler = None
    if schedule == "cosine":
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max_epochs * steps_per_epoch)
    elif schedule == "onecycle":
        scheduler = torch.optim.lr_scheduler.OneCycleLR(
            optimiser, max_lr=float(settings["learning_rate"]), total_steps=max_epochs * steps_per_epoch
        )
    generator = torch.Generator(device="cpu").manual_seed(seed)
    report = FitReport(device=str(device), threads=int(threads))
    best_state = copy.deepcopy(model.state_dict())
    best = -np.inf if higher_is_better else np.inf
    since_best = 0
    for epoch in range(max_epochs):
        model.train()
        order = torch.randperm(n, generator=generator).to(device)
        for start in range(0, n, batch):
            idx = order[start : start + batch]
            optimiser.zero_grad(set_to_none=True)
            loss = loss_fn(model(x[idx]).squeeze(-1), y[idx])
            loss.backward()
            optimiser.step()
            if scheduler is not None:
                scheduler.step()
        model.eval()
        with torch.no_grad():
            value = float(score_validation(model))
        report.history.append(value)
        report.epochs = epoch + 1
        improved = value > best if higher_is_better else value < best
        if not select_best:
            best, report.best_epoch, report.best_value = value, epoch, value
        elif improved:
            best, since_best = value, 0
            report.best_epoch, report.best_value = epoch, value
            best_state = copy.deepcopy(model.state_dict())
        else:
            since_best += 1
        if epoch % 50 == 0:
            log.info("epoch %d validation %.5f best %.5f (epoch %d)", epoch, value, best, report.best_epoch)
        if since_best >= patience:
            break
    if select_best:
        model.load_state_dict(best_state)
    model.eval()
    report.seconds = time.perf_counter() - started
    log.info("stopped after %d epochs; best epoch %d validation %.5f; %.1f s", report.epochs, report.best_epoch, best, report.seconds)
    return report


def predict(model: nn.Module, x: np.ndarray, device: torch.device | None = None, chunk: int = 65536) -> np.ndarray:
    """Raw network outputs for a scaled matrix, in eval mode, in chunks."""
    device = device or next(model.parameters()).device
    model.eval()
    outs = []
    with torch.no_grad():
        for start in range(0, len(x), chunk):
            xb = torch.as_tensor(x[start : start + chunk], dtype=torch.float32, device=device)
            outs.append(model(xb).cpu().numpy())
    return np.concatenate(outs) if outs else np.zeros((0, model[-1].out_features), dtype=np.float32)
