"""Type stubs of the Rust extension ``quadgain._core`` (hand-written; see rust/py)."""

import os
import pathlib
from typing import Final, final

import numpy as np
import numpy.typing as npt

__version__: Final[str]
FEATURE_NAMES: Final[list[str]]
FEATURE_CLIP: Final[float]
SCENARIOS: Final[list[str]]
MAX_NUM_ENVS: Final[int]
MAX_NUM_THREADS: Final[int]
SNAPSHOT_VERSION: Final[int]

def default_distribution() -> str:
    """The default training distribution spec (``quadgain_env::distribution``), as JSON."""
def default_oracle_settings() -> str:
    """The default oracle settings (``quadgain_env::oracle``), as JSON."""
def oracle_episodes(
    distribution_json: str,
    split: str,
    indices: list[int],
    settings_json: str,
    num_threads: int,
    behaviour: str = "oracle",
    regulator: str | os.PathLike[str] | None = None,
    label: bool = True,
) -> dict[str, object]:
    """Fly episodes of a split (``train``/``validation``/``test``/``nominal``) and label them.

    Returns numpy arrays: per label ``windows (N, W, 20) f32``, ``alpha_star``, ``alpha_prev``
    ``(N, 12)``, ``cost_star``, ``cost_zero``, ``mse_star``, ``mse_zero``, ``episode``
    (position in ``indices``), ``period``; per episode ``ep_index``, ``ep_seed``,
    ``ep_scenario_id``, ``ep_scenario`` (names), ``ep_scenario_json`` (the scenarios flown), ``ep_perturbation (E, 4)``,
    ``ep_wind_scale``, ``ep_fault_efficiency``, ``ep_rmse_m``, ``ep_crashed``, ``ep_periods``.
    """

def study_plan(spec_json: str | None = None, quick: bool = False) -> list[str]:
    """The jobs of a study spec (``quadgain_env::study::StudySpec`` JSON; None: the built-in
    default, or the quick preset when ``quick``), one JSON string per job, in plan order."""
def fly_study_jobs(
    jobs: list[str], regulator: str | os.PathLike[str] | None = None, threads: int = 1
) -> list[str]:
    """Fly study jobs (JSON strings from ``study_plan``) with the GIL released; one JSON row
    per job, in job order, each carrying its ``id``. A row depends only on its job. Ctrl-C
    raises ``KeyboardInterrupt`` after the flights in progress (a few per thread)."""
def write_study_report(
    rows: list[str], out_dir: str | os.PathLike[str], inputs: list[str | os.PathLike[str]] = ...
) -> None:
    """Write ``rows.json`` and the Markdown tables of ``rows`` (any split, any order) into ``out_dir``.

    The folder is locked while writing (a busy one raises ``OutputError``); each file is written
    atomically and none may replace one of ``inputs``."""

@final
class Env:
    """One environment built from a JSON ``EnvConfig`` (see ``quadgain.env.build_config``)."""

    def __init__(self, config_json: str, seed: int) -> None:
        """Build, seeded ``seed`` (its first episode started with the stream's first draw)."""
    def reset(self, seed: int, options_json: str | None = None) -> npt.NDArray[np.float32]:
        """Start an episode with the core seed ``seed`` itself (the CLI's ``--seed``)."""
    def reset_seeded(self, seed: int | None = None, options_json: str | None = None) -> npt.NDArray[np.float32]:
        """Start an episode under the seeding rule (``seed`` restarts the episode stream,
        None continues it); returns the first ``(W, 20)`` observation."""
    def step(
        self, action: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, object]]:
        """One control period: ``(obs, reward, terminated, truncated, info)``."""
    def snapshot(self) -> bytes:
        """The evolving state as bytes (JSON, with format version and config fingerprint)."""
    def restore(self, data: bytes) -> None:
        """Continue bit-identically from ``snapshot()`` bytes of an env of the same config."""
    def render_state(self) -> tuple[list[float], list[float], list[float], float]:
        """``(position m, euler rad, reference position m, t s)`` of the true state."""
    def path_points(self, n: int) -> npt.NDArray[np.float64]:
        """``n`` reference positions evenly spaced in time, ``(n, 3)``."""
    @property
    def window(self) -> int: ...
    @property
    def period_s(self) -> float: ...
    @property
    def scenario_name(self) -> str: ...
    @property
    def distribution_episode(self) -> int | None: ...
    @property
    def episode_periods(self) -> int: ...
    @property
    def episode_seed(self) -> int: ...
    @property
    def elapsed_steps(self) -> int: ...
    @property
    def config_fingerprint(self) -> int: ...
    def alpha_bounds(self) -> tuple[list[float], list[float]]:
        """The certified gain box ``(lower, upper)`` every action is projected into."""

@final
class BatchEnv:
    """``num_envs`` envs stepped in one call, in parallel, with the GIL released."""

    def __init__(self, config_json: str, num_envs: int, num_threads: int, seed: int) -> None: ...
    def reset(
        self,
        seeds: list[int | None] | None = None,
        mask: list[bool] | None = None,
        options_json: str | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, object]]:
        """Reset the envs of ``mask`` (all without one); returns ``((N, W, 20), info)``."""
    def step(
        self, actions: npt.NDArray[np.float64], same_step: bool = False
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, npt.NDArray[np.generic]],
    ]:
        """Step every env with ``(N, 12)`` actions."""
    def terminal_observations(self) -> npt.NDArray[np.float32]:
        """Final observations of the episodes that ended in the last same-step step."""
    def snapshot(self, index: int) -> bytes:
        """Env ``index``'s state as bytes (as ``Env.snapshot``)."""
    def restore(self, index: int, data: bytes) -> None:
        """Continue env ``index`` from snapshot bytes of an env of the same config."""
    def env_state(self, index: int) -> dict[str, object]:
        """``scenario_name``, ``episode_seed``, ``elapsed_steps``, ``episode_periods``, ``done``."""
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...

@final
class Regulator:
    """An exported Table-2 Transformer run by the pure-Rust forward pass (no torch)."""

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        """Load an export (its ``.json`` manifest, ``.safetensors`` weights or their stem); ``None``: the shipped one."""
    def __call__(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        """``(W, 20)`` -> ``(12,)`` alpha, or ``(N, W, 20)`` -> ``(N, 12)`` (batched)."""
    @property
    def window(self) -> int: ...
    @property
    def features(self) -> int: ...
    @property
    def output_names(self) -> list[str]: ...
    @property
    def weights_path(self) -> pathlib.Path | None: ...
    @property
    def manifest_path(self) -> pathlib.Path | None: ...
    @property
    def shipped(self) -> bool: ...
    @property
    def shipped_manifest(self) -> str | None: ...
