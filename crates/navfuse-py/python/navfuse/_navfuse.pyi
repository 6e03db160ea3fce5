# Typed stubs of the native module (crates/navfuse-py/src/lib.rs). Input columns cross as
# (name, contiguous float64 array, start, stride): row k is array[start + k * stride], read
# in place; output columns as (name, float64 array), the solution's `status` a list of str.
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

_Cols = Sequence[Tuple[str, np.ndarray, int, int]]
_OutCols = List[Tuple[str, Union[np.ndarray, List[str]]]]

class NavfuseError(ValueError): ...

def replay_tables(
    imu: _Cols,
    gnss: _Cols,
    odo: Optional[_Cols],
    config_kind: str,
    config: str,
    smooth: bool,
    gnss_outages: Sequence[Tuple[float, float]],
    start: Optional[float],
    end: Optional[float],
    out_rate_hz: Optional[float],
) -> Tuple[_OutCols, Dict[str, Any]]: ...
def replay_log(
    path: str,
    config_kind: Optional[str],
    config: Optional[str],
    smooth: bool,
    gnss_outages: Sequence[Tuple[float, float]],
    start: Optional[float],
    end: Optional[float],
    out_rate_hz: Optional[float],
    imu_instance: Optional[int],
) -> Tuple[_OutCols, Dict[str, Any]]: ...
def read_log(path: str) -> Dict[str, Any]: ...
def evaluate_files(solution: str, reference: str, config: Optional[str] = ...) -> str: ...

class Stream:
    def __init__(
        self,
        config_kind: str,
        config: str,
        smooth: bool,
        gnss_outages: Sequence[Tuple[float, float]],
        start: Optional[float],
        end: Optional[float],
        out_rate_hz: Optional[float],
    ) -> None: ...
    def push_imu(self, t_s: float, gyro: List[float], accel: List[float]) -> None: ...
    def push_gnss(
        self,
        t_s: float,
        lat_deg: float,
        lon_deg: float,
        height_m: float,
        vel_n_mps: Optional[List[float]] = ...,
        pos_std_m: Optional[List[float]] = ...,
        vel_std_mps: Optional[List[float]] = ...,
        fix_type: Optional[int] = ...,
        num_sats: Optional[int] = ...,
        hdop: Optional[float] = ...,
        heading_deg: Optional[float] = ...,
        heading_std_deg: Optional[float] = ...,
    ) -> None: ...
    def finish(self) -> Tuple[_OutCols, Dict[str, Any]]: ...

def batch_row(
    path: str, solution: str, config: Optional[str] = ..., out_rate_hz: Optional[float] = ...
) -> Dict[str, Any]: ...

BATCH_COLUMNS: List[str]
