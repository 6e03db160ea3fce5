# Typed stubs of the navfuse package (python/navfuse/__init__.py).
import os
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._navfuse import NavfuseError as NavfuseError

# A numpy structured array, a pandas DataFrame or a dict of 1-D numeric arrays, with the
# CSV column names of `navfuse replay`.
Table = Union[np.ndarray, "pandas.DataFrame", Mapping[str, npt.ArrayLike]]
# A path to a TOML file, TOML text, or the same as a dict.
Config = Union[str, "os.PathLike[str]", Mapping[str, Any]]
Path = Union[str, "os.PathLike[str]"]

class Solution(Dict[str, np.ndarray]):
    def to_pandas(self) -> "pandas.DataFrame": ...

def replay(
    imu: Table,
    gnss: Table,
    config: Config,
    *,
    odo: Optional[Table] = ...,
    smooth: bool = ...,
    gnss_outages: Iterable[Sequence[float]] = ...,
    start: Optional[float] = ...,
    end: Optional[float] = ...,
    out_rate_hz: Optional[float] = ...,
) -> Tuple[Solution, Dict[str, Any]]: ...
def replay_log(
    path: Path,
    config: Optional[Config] = ...,
    *,
    smooth: bool = ...,
    gnss_outages: Iterable[Sequence[float]] = ...,
    start: Optional[float] = ...,
    end: Optional[float] = ...,
    out_rate_hz: Optional[float] = ...,
    imu_instance: Optional[int] = ...,
) -> Tuple[Solution, Dict[str, Any]]: ...
def read_log(path: Path) -> Dict[str, Any]: ...
def evaluate(
    solution: Union[Path, Table], reference: Union[Path, Table], *, config: Optional[Config] = ...
) -> Dict[str, Any]: ...

class Navigator:
    def __init__(
        self,
        config: Config,
        *,
        smooth: bool = ...,
        gnss_outages: Iterable[Sequence[float]] = ...,
        start: Optional[float] = ...,
        end: Optional[float] = ...,
        out_rate_hz: Optional[float] = ...,
    ) -> None: ...
    def push_imu(self, t_s: float, gyro: Sequence[float], accel: Sequence[float]) -> None: ...
    def push_gnss(
        self,
        t_s: float,
        lat_deg: float,
        lon_deg: float,
        height_m: float,
        *,
        vel_n_mps: Optional[Sequence[float]] = ...,
        pos_std_m: Optional[Sequence[float]] = ...,
        vel_std_mps: Optional[Sequence[float]] = ...,
        fix_type: Optional[int] = ...,
        num_sats: Optional[int] = ...,
        hdop: Optional[float] = ...,
        heading_deg: Optional[float] = ...,
        heading_std_deg: Optional[float] = ...,
    ) -> None: ...
    def solution(self) -> Tuple[Solution, Dict[str, Any]]: ...
