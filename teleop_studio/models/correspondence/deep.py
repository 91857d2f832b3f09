"""The seed's deep correspondence network, trained with PyTorch and run per frame on a fused numpy path.

Architecture (seed, Fig. 2 and Sec. III): 14 inputs -> a 64-unit ReLU input layer -> five hidden layers of
64 sigmoid units -> a linear 7-unit output (radians). MSE loss, Adam, trained until the training loss changes
by less than 1e-4 over the last ten epochs (``convergence_tol`` over ``convergence_window``), with an epoch cap
so a run always ends; whether it converged is recorded in the model's fit info. Inputs are standardized; the
output bias starts at the training targets' mean so the sigmoid stack does not spend epochs learning offsets.

Per-frame inference does not go through torch: for one 14-vector, torch's dispatch costs ~10 us per layer,
so the seven layers run as numpy matmuls on float64 copies of the weights (``FusedMlp``), ~15 us a frame.
``tests/test_correspondence_models.py`` pins the numpy path to the torch module.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from torch import nn

from teleop_studio.models.correspondence.features import N_FEATURES
from teleop_studio.models.correspondence.regressor import N_JOINTS, ArmRegressor, FitInfo, ModelError, Standardizer

FILE_FORMAT = 1


@dataclass(frozen=True)
class DeepConfig:
    width: int = 64
    hidden_layers: int = 5
    learning_rate: float = 1e-3
    batch_size: int = 256
    max_epochs: int = 400
    convergence_tol: float = 1e-4  # rad^2: |loss(e) - loss(e - window)| below this ends training
    convergence_window: int = 10
    threads: int = 1  # one thread: deterministic for a seed, and folds run in parallel processes instead

    def __post_init__(self) -> None:
        if self.width < 1 or self.hidden_layers < 1 or self.batch_size < 1 or self.max_epochs < 1:
            raise ModelError(f"{self}: width, hidden_layers, batch_size and max_epochs must be positive")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ModelError(f"learning_rate must be positive, got {self.learning_rate}")


def build_network(config: DeepConfig) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Linear(N_FEATURES, config.width), nn.ReLU()]
    for _ in range(config.hidden_layers):
        layers += [nn.Linear(config.width, config.width), nn.Sigmoid()]
    layers.append(nn.Linear(config.width, N_JOINTS))
    return nn.Sequential(*layers)


class FusedMlp:
    """The trained network's forward pass in numpy, for one frame or a batch."""

    def __init__(self, network: nn.Sequential):
        linears = [m for m in network if isinstance(m, nn.Linear)]
        self.weights = [m.weight.detach().double().numpy().T.copy() for m in linears]  # (in, out) each
        self.biases = [m.bias.detach().double().numpy().copy() for m in linears]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        w, b = self.weights, self.biases
        h = np.maximum(x @ w[0] + b[0], 0.0)
        for i in range(1, len(w) - 1):
            h = 1.0 / (1.0 + np.exp(-(h @ w[i] + b[i])))
        return h @ w[-1] + b[-1]


def converged(losses: list[float], window: int, tol: float) -> bool:
    """The seed's stopping rule: the training loss moved less than ``tol`` over the last ``window`` epochs."""
    return len(losses) > window and abs(losses[-1] - losses[-1 - window]) < tol


class DeepRegressor(ArmRegressor):
    kind: ClassVar[str] = "deep"
    label: ClassVar[str] = "Deep Network"

    def __init__(self, side: str, seed: int = 0, config: DeepConfig | None = None):
        super().__init__(side, seed)
        self.config = config or DeepConfig()
        self.network = build_network(self.config)
        self._fused: FusedMlp | None = None

    def _fit(self, x_std: np.ndarray, targets_rad: np.ndarray, progress: bool) -> FitInfo:
        cfg = self.config
        previous_threads = torch.get_num_threads()
        torch.set_num_threads(cfg.threads)
        try:
            torch.manual_seed(self.seed)
            self.network = build_network(cfg)
            with torch.no_grad():
                last = self.network[-1]
                assert isinstance(last, nn.Linear)
                last.bias.copy_(torch.as_tensor(targets_rad.mean(axis=0), dtype=torch.float32))
            x = torch.as_tensor(x_std, dtype=torch.float32)
            y = torch.as_tensor(targets_rad, dtype=torch.float32)
            losses = self._train(x, y, progress)
        finally:
            torch.set_num_threads(previous_threads)
        self.network.eval()
        self._fused = FusedMlp(self.network)
        done = converged(losses, cfg.convergence_window, cfg.convergence_tol)
        return FitInfo(0, len(x_std), 0.0, epochs=len(losses), converged=done, final_loss=losses[-1])

    def _train(self, x: torch.Tensor, y: torch.Tensor, progress: bool) -> list[float]:
        cfg = self.config
        optimizer = torch.optim.Adam(self.network.parameters(), lr=cfg.learning_rate)
        loss_fn = nn.MSELoss()
        shuffle = torch.Generator().manual_seed(self.seed)
        losses: list[float] = []
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=cfg.max_epochs, desc=f"deep {self.side}", unit="epoch", leave=False)
        self.network.train()
        for _ in range(cfg.max_epochs):
            order = torch.randperm(len(x), generator=shuffle)
            total = 0.0
            for start in range(0, len(x), cfg.batch_size):
                idx = order[start : start + cfg.batch_size]
                optimizer.zero_grad(set_to_none=True)
                loss = loss_fn(self.network(x[idx]), y[idx])
                loss.backward()
                optimizer.step()
                total += float(loss.detach()) * len(idx)
            losses.append(total / len(x))
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{losses[-1]:.5f}")
            if not math.isfinite(losses[-1]):
                raise ModelError(f"deep ({self.side} arm): the training loss became {losses[-1]}; lower learning_rate")
            if converged(losses, cfg.convergence_window, cfg.convergence_tol):
                break
        if bar is not None:
            bar.close()
        return losses

    def _fused_path(self) -> FusedMlp:
        if self._fused is None:
            self._fused = FusedMlp(self.network)
        return self._fused

    def _predict_one(self, x_std: np.ndarray) -> np.ndarray:
        return self._fused_path()(x_std)

    def _predict_batch(self, x_std: np.ndarray) -> np.ndarray:
        return self._fused_path()(x_std)

    def torch_predict_batch(self, inputs: np.ndarray) -> np.ndarray:
        """The torch module's own output (float32), to check and to time the fused path against."""
        x = torch.as_tensor(self._standardizer().forward(np.asarray(inputs, dtype=np.float64)), dtype=torch.float32)
        with torch.no_grad():
            return self.network(x).double().numpy()

    def _save(self, path: Path) -> None:
        assert self.x_std is not None and self.fit_info is not None
        info = asdict(self.fit_info)
        torch.save(
            {
                "format": FILE_FORMAT,
                "kind": self.kind,
                "side": self.side,
                "seed": self.seed,
                "config": asdict(self.config),
                "x_mean": torch.as_tensor(self.x_std.mean),
                "x_scale": torch.as_tensor(self.x_std.scale),
                "fit_info": info,
                "state_dict": self.network.state_dict(),
            },
            path,
        )

    @classmethod
    def load(cls, path: Path) -> DeepRegressor:
        try:  # weights_only: a model file can hold tensors and plain values, never code
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # a truncated or foreign file raises many kinds
            raise ModelError(f"{path}: not a readable model file ({type(exc).__name__}: {exc})") from exc
        if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT or payload.get("kind") != "deep":
            raise ModelError(f"{path}: not a Teleop Studio deep correspondence model (format {FILE_FORMAT})")
        model = cls(payload["side"], payload["seed"], DeepConfig(**payload["config"]))
        model.network.load_state_dict(payload["state_dict"])
        model.network.eval()
        model.x_std = Standardizer(payload["x_mean"].double().numpy(), payload["x_scale"].double().numpy())
        model.fit_info = FitInfo(**payload["fit_info"])
        model._fused = FusedMlp(model.network)
        return model
