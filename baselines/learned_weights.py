"""The weights file of a learned policy: an MLP in a ``.npz``, with metadata checked on load.

File layout (``numpy.savez``): ``W0, b0, W1, b1, ...`` (layer k maps ``x @ W_k + b_k``, tanh
on every hidden layer, linear output = the action mean ``mu``), ``log_std`` (the training
policy's state-independent log standard deviation, unused when acting deterministically)
and ``metadata``, a JSON string:

``format``           :data:`FORMAT`
``scenario``         name of the scenario the policy was trained on
``scenario_digest``  :meth:`Scenario.digest` at training time (informative)
``feature_version``  :data:`stt_env.baselines.learned_features.FEATURE_VERSION` at training time
``layer_sizes``      [F, hidden..., dim]
``training_steps``   env steps of training (scenario steps, each with M agent transitions)
``seed``             the training seed
``algorithm``        e.g. "ppo", plus any other keys (reward, wall time, ...)

Shipped weights live in ``stt_env/data/policies/<algorithm>_<scenario>.npz`` (``ppo``: plain PPO;
``ppo-shield``: PPO trained with the tube shield in the loop and an intervention penalty).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .learned_features import FEATURE_VERSION

__all__ = ["MLPWeights", "FORMAT", "WEIGHTS_DIR", "shipped_weights", "REQUIRED_METADATA"]

FORMAT = "stt_env.mlp_policy/1"
REQUIRED_METADATA = (
    "format",
    "scenario",
    "feature_version",
    "layer_sizes",
    "training_steps",
    "seed",
)
#: Where the package's trained weights are shipped.
WEIGHTS_DIR = Path(str(resources.files("stt_env").joinpath("data", "policies")))


def shipped_weights(scenario_name: str, algorithm: str = "ppo") -> Path:
    """Path of the shipped weights for ``scenario_name``; ``FileNotFoundError`` naming it if
    none."""
    path = WEIGHTS_DIR / f"{algorithm}_{scenario_name}.npz"
    if not path.is_file():
        have = sorted(p.stem[len(algorithm) + 1 :] for p in WEIGHTS_DIR.glob(f"{algorithm}_*.npz"))
        raise FileNotFoundError(
            f"no {algorithm} weights are shipped for scenario {scenario_name!r} (shipped: {have}); "
            f"train them with benchmarks/train_ppo.py --scenario {scenario_name} and pass "
            "weights=<file.npz>"
        )
    return path


@dataclass
class MLPWeights:
    """An MLP policy's parameters and metadata (see the module docstring).

    Attributes
    ----------
    weights : list of ndarray
        ``W_k``, shape (in_k, out_k).
    biases : list of ndarray
        ``b_k``, shape (out_k,).
    log_std : ndarray, shape (dim,)
    metadata : dict
    source : str, optional
        The file name it was loaded from (named in errors).
    """

    weights: list
    biases: list
    log_std: np.ndarray
    metadata: dict = field(default_factory=dict)
    source: str | None = field(default=None, repr=False)  # the file name, for error messages

    def __post_init__(self) -> None:
        self.weights = [np.asarray(w, dtype=np.float64) for w in self.weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in self.biases]
        self.log_std = np.asarray(self.log_std, dtype=np.float64).reshape(-1)
        self.metadata = dict(self.metadata)
        self.metadata.setdefault("format", FORMAT)
        self.metadata.setdefault("feature_version", FEATURE_VERSION)
        self.check()
        self.metadata["layer_sizes"] = self.layer_sizes

    @property
    def layer_sizes(self) -> list[int]:
        """[F, hidden..., dim]."""
        return [int(self.weights[0].shape[0])] + [int(w.shape[1]) for w in self.weights]

    def check(self, where: str = "MLP weights") -> None:
        """``ValueError`` naming ``where`` and the problem if the arrays are inconsistent or not
        finite."""
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError(
                f"{where}: need one bias per weight matrix, got {len(self.weights)} and "
                f"{len(self.biases)}"
            )
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            if w.ndim != 2 or b.ndim != 1 or b.shape != (w.shape[1],):
                raise ValueError(
                    f"{where}: layer {k} has W{k} {w.shape} and b{k} {b.shape}; expected (in, out) "
                    "and (out,)"
                )
            if k and w.shape[0] != self.weights[k - 1].shape[1]:
                raise ValueError(
                    f"{where}: W{k} takes {w.shape[0]} inputs but layer {k - 1} gives "
                    f"{self.weights[k - 1].shape[1]}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"{where}: layer {k} has non-finite parameters")
        if (
            self.log_std.shape != (self.weights[-1].shape[1],)
            or not np.isfinite(self.log_std).all()
        ):
            raise ValueError(
                f"{where}: log_std must be finite with shape ({self.weights[-1].shape[1]},), "
                f"got {self.log_std.shape}"
            )

    def mean(self, features: np.ndarray) -> np.ndarray:
        """The action mean ``mu``, shape (..., dim), of features (..., F) (float64)."""
        x = np.asarray(features, dtype=np.float64)
        if x.shape[-1] != self.layer_sizes[0]:
            raise ValueError(f"the network takes {self.layer_sizes[0]} features, got {x.shape[-1]}")
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = x @ w + b
            if k < last:
                x = np.tanh(x)
        return x

    # -- file -------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` (see the module docstring); returns the path."""
        missing = [k for k in REQUIRED_METADATA if k not in self.metadata]
        if missing:
            raise ValueError(f"metadata lacks {missing}; required: {list(REQUIRED_METADATA)}")
        arrays = {f"W{k}": w for k, w in enumerate(self.weights)}
        arrays.update({f"b{k}": b for k, b in enumerate(self.biases)})
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:  # savez would append .npz to a name without it
            np.savez(
                fh,
                log_std=self.log_std,
                metadata=np.array(json.dumps(self.metadata, sort_keys=True)),
                **arrays,
            )
        return path

    @classmethod
    def load(
        cls,
        path: str | Path,
        scenario: Any = None,
        features: int | None = None,
        action_dim: int | None = None,
    ) -> "MLPWeights":
        """Read and check a weights file.

        Parameters
        ----------
        path : str or Path
        scenario : Scenario, optional
            When given, the file must have been trained on a scenario of this name.
        features, action_dim : int, optional
            When given, the network's input and output sizes must match.

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a weights file, missing or mismatched metadata (naming the key and both values).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no weights file {str(path)!r}")
        where = f"weights file {path.name!r}"
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:  # noqa: BLE001 - zip, pickle and format errors all mean 'not ours'
            raise ValueError(
                f"{where} is not a readable .npz ({type(exc).__name__}: {exc})"
            ) from None
        if "metadata" not in arrays:
            raise ValueError(f"{where} has no 'metadata' entry; it has {sorted(arrays)}")
        try:
            meta = json.loads(str(arrays.pop("metadata")))
        except ValueError:
            raise ValueError(f"{where}: 'metadata' is not JSON") from None
        if not isinstance(meta, dict):
            raise ValueError(
                f"{where}: 'metadata' must be a JSON object, got {type(meta).__name__}"
            )
        missing = [k for k in REQUIRED_METADATA if k not in meta]
        if missing:
            raise ValueError(f"{where}: metadata lacks {missing}")
        if meta["format"] != FORMAT:
            raise ValueError(f"{where} has format {meta['format']!r}, expected {FORMAT!r}")
        if meta["feature_version"] != FEATURE_VERSION:
            raise ValueError(
                f"{where} was trained on feature version {meta['feature_version']!r}, this code "
                f"computes version {FEATURE_VERSION}; retrain it"
            )
        n = sum(1 for k in arrays if k.startswith("W"))
        try:
            weights = [arrays[f"W{k}"] for k in range(n)]
            biases = [arrays[f"b{k}"] for k in range(n)]
            log_std = arrays["log_std"]
        except KeyError as exc:
            raise ValueError(f"{where} lacks array {exc.args[0]!r}") from None
        try:
            out = cls(weights, biases, log_std, meta)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        if list(meta["layer_sizes"]) != out.layer_sizes:
            raise ValueError(
                f"{where}: metadata layer_sizes {meta['layer_sizes']} differ from the arrays' "
                f"{out.layer_sizes}"
            )
        out.source = path.name
        return out.require(scenario, features, action_dim)

    def require(
        self, scenario: Any = None, features: int | None = None, action_dim: int | None = None
    ) -> "MLPWeights":
        """``self`` if trained for ``scenario`` (by name) with these input / output sizes;
        ``ValueError`` otherwise."""
        where = f"weights file {self.source!r}" if self.source else "MLP weights"
        bank = self.metadata.get("bank")  # trained on a task bank: any task of its kind
        if scenario is not None and bank is not None:
            kind = (bank["dynamics"], bank["n_agents"], bank["n_obstacles"])
            if (scenario.dynamics, len(scenario.agents), len(scenario.obstacles)) != kind:
                raise ValueError(
                    f"{where} was trained on a bank of {bank['dynamics']} tasks with "
                    f"{bank['n_agents']} agents and {bank['n_obstacles']} unsafe boxes, not on "
                    f"a task like {scenario.name!r}"
                )
        elif scenario is not None and self.metadata.get("scenario") != scenario.name:
            raise ValueError(
                f"{where} was trained on scenario {self.metadata.get('scenario')!r}, not "
                f"{scenario.name!r}"
            )
        if features is not None and self.layer_sizes[0] != features:
            raise ValueError(
                f"{where} takes {self.layer_sizes[0]} features, the scenario gives {features}"
            )
        if action_dim is not None and self.layer_sizes[-1] != action_dim:
            raise ValueError(
                f"{where} outputs {self.layer_sizes[-1]} commands, the scenario needs {action_dim}"
            )
        return self
