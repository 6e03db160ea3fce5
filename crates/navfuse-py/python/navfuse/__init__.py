"""navfuse for Python: the navfuse CLI's replay, log reader and scorer on arrays.

Inputs are tables with the CSV column names of ``navfuse replay`` (``t_s`` or ``time_s``,
``gyro_x`` .. ``accel_z`` for the IMU; ``lat_deg``, ``lon_deg``, ``height_m``, optional
``vel_n`` .., ``std_n`` .. for GNSS; every alias the CLI accepts): a numpy structured array,
a pandas DataFrame or a dict of 1-D arrays. A NaN in an optional GNSS column stands for an
empty CSV cell. Solutions come back as a :class:`Solution` (a dict of numpy arrays with the
solution CSV's columns) and the run's summary as a dict. The native code runs with the GIL
released. Errors the CLI would report are :class:`NavfuseError` with the CLI's message.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from typing import Any, Dict, Iterable, Optional, Sequence, Tuple

import numpy as np

from . import _navfuse
from ._navfuse import NavfuseError

__all__ = [
    "NavfuseError",
    "Solution",
    "replay",
    "replay_log",
    "read_log",
    "evaluate",
    "Navigator",
]


class Solution(dict):
    """The solution: column name -> numpy array (``status`` as strings, the rest float64;
    a value that does not exist yet, an empty CSV cell, is NaN)."""

    def to_pandas(self):
        """The solution as a pandas DataFrame, columns in the CSV's order."""
        import pandas as pd

        return pd.DataFrame({k: v for k, v in self.items()})


_F8 = np.dtype(np.float64)


def _packed_records(table: np.ndarray) -> Optional[Tuple[np.ndarray, int]]:
    """A 1-D, C-contiguous structured array whose fields are all float64 (native order) at
    offsets of whole float64s, in a buffer aligned for float64: its buffer seen as float64 (no copy) and the values per
    record; None for any other layout."""
    dt = table.dtype
    if table.ndim != 1 or not table.flags.c_contiguous or dt.itemsize % 8 or dt.itemsize == 0:
        return None
    if any(dt.fields[n][0] != _F8 or dt.fields[n][1] % 8 for n in dt.names):
        return None
    flat = table.view(_F8)
    # The records' own alignment is a byte: the float64 view says whether the buffer is
    # aligned for float64 (an unaligned buffer is read field by field, converted).
    return (flat, dt.itemsize // 8) if flat.flags.aligned else None


def _columns(table: Any, what: str) -> list:
    """A table -> [(name, float64 array, start, stride)]: the column's row k is
    ``array[start + k * stride]``. A float64 column is passed as it is (start 0, stride 1),
    the fields of packed float64 records as the records' buffer: the native code reads them
    where they are. Any other column (another dtype, not contiguous) is converted to float64
    once."""
    if table is None:
        raise TypeError(f"{what}: no table given")
    if isinstance(table, np.ndarray):
        if table.dtype.names is None:
            raise TypeError(
                f"{what}: a numpy array needs named fields (a structured array), got dtype {table.dtype}"
            )
        packed = _packed_records(table)
        if packed is not None:
            flat, stride = packed
            return [(n, flat, table.dtype.fields[n][1] // 8, stride) for n in table.dtype.names]
        items = [(n, table[n]) for n in table.dtype.names]
    elif hasattr(table, "columns") and hasattr(table, "to_numpy") and hasattr(table, "__getitem__"):
        items = [(str(n), table[n].to_numpy()) for n in table.columns]
    elif isinstance(table, Mapping):
        items = list(table.items())
    else:
        raise TypeError(
            f"{what}: expected a numpy structured array, a pandas DataFrame or a dict of "
            f"arrays, got {type(table).__name__}"
        )
    out = []
    for name, values in items:
        if not isinstance(name, str):
            raise TypeError(f"{what}: column names must be strings, got {name!r}")
        arr = np.asarray(values)
        if arr.ndim != 1:
            raise ValueError(f"{what}: column {name} must be 1-D, got shape {arr.shape}")
        if arr.dtype.kind not in "fiu":
            raise TypeError(
                f"{what}: column {name} has dtype {arr.dtype}: navfuse needs numbers (float or int)"
            )
        # No copy when the column is already contiguous, aligned float64 in native order.
        out.append((name, np.require(arr, dtype=_F8, requirements=["C", "A"]), 0, 1))
    return out


def _config(config: Any) -> Tuple[str, str]:
    """A config -> (kind, value): a path, TOML text or a dict."""
    if isinstance(config, os.PathLike):
        return ("path", os.fspath(config))
    if isinstance(config, Mapping):
        return ("json", json.dumps(config))
    if isinstance(config, str):
        # TOML text has a key = value line or a [section]; a file name has neither.
        if "\n" in config or "=" in config or config.lstrip().startswith("["):
            return ("toml", config)
        return ("path", config)
    raise TypeError(
        f"config: expected a TOML string, a path or a dict, got {type(config).__name__}"
    )


def _outages(gnss_outages: Iterable[Sequence[float]]) -> list:
    out = []
    for w in gnss_outages:
        try:
            start, duration = w
        except (TypeError, ValueError):
            raise TypeError(
                f"gnss_outages: each window is (start_s, duration_s), got {w!r}"
            ) from None
        out.append((float(start), float(duration)))
    return out


def _opt_float(name: str, v: Any) -> Optional[float]:
    if v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected a number, got {v!r}") from None


def _solution(cols: list) -> Solution:
    sol = Solution()
    for name, values in cols:
        if isinstance(values, np.ndarray):
            sol[name] = values  # float64, made by the native code for this solution
        else:
            sol[name] = np.array(values, dtype=object)
    return sol


def replay(
    imu: Any,
    gnss: Any,
    config: Any,
    *,
    odo: Any = None,
    smooth: bool = False,
    gnss_outages: Iterable[Sequence[float]] = (),
    start: Optional[float] = None,
    end: Optional[float] = None,
    out_rate_hz: Optional[float] = None,
) -> Tuple[Solution, Dict[str, Any]]:
    """``navfuse replay --imu --gnss [--odo]`` on tables: returns (solution, summary).

    ``gnss_outages`` are (start_s, duration_s) windows whose GNSS epochs are dropped
    (``--gnss-outage``); ``start``/``end`` select a span (s), ``out_rate_hz`` thins the rows
    (``--out-rate``), ``smooth`` runs the backward pass (``--smooth``)."""
    imu_c = _columns(imu, "imu")
    gnss_c = _columns(gnss, "gnss")
    odo_c = None if odo is None else _columns(odo, "odo")
    kind, value = _config(config)
    cols, summary = _navfuse.replay_tables(
        imu_c,
        gnss_c,
        odo_c,
        kind,
        value,
        bool(smooth),
        _outages(gnss_outages),
        _opt_float("start", start),
        _opt_float("end", end),
        _opt_float("out_rate_hz", out_rate_hz),
    )
    return _solution(cols), summary


def replay_log(
    path: "os.PathLike[str] | str",
    config: Any = None,
    *,
    smooth: bool = False,
    gnss_outages: Iterable[Sequence[float]] = (),
    start: Optional[float] = None,
    end: Optional[float] = None,
    out_rate_hz: Optional[float] = None,
    imu_instance: Optional[int] = None,
) -> Tuple[Solution, Dict[str, Any]]:
    """``navfuse replay LOG`` (PX4 ULog, ArduPilot DataFlash, MAVLink tlog): returns
    (solution, summary). Without ``config`` the autopilot's default setup is used, with the
    log's own parameters over it, as the CLI does."""
    kind, value = (None, None) if config is None else _config(config)
    cols, summary = _navfuse.replay_log(
        os.fspath(path),
        kind,
        value,
        bool(smooth),
        _outages(gnss_outages),
        _opt_float("start", start),
        _opt_float("end", end),
        _opt_float("out_rate_hz", out_rate_hz),
        None if imu_instance is None else int(imu_instance),
    )
    return _solution(cols), summary


def _arrays(cols: list) -> Dict[str, np.ndarray]:
    return dict(cols)  # name -> float64 array, made by the native code


def read_log(path: "os.PathLike[str] | str") -> Dict[str, Any]:
    """The samples of a drone log: ``imu`` (one dict per IMU instance: ``id``, ``name``,
    ``rate_hz`` and ``data``, the columns ``time_s, dt_s, gyro_x.. (rad/s), accel_x..
    (m/s^2)``), ``gnss`` and ``onboard`` (the autopilot's estimate) as dicts of arrays in the
    CSV vocabulary, plus ``format``, ``vehicle``, ``firmware``."""
    d = _navfuse.read_log(os.fspath(path))
    for inst in d["imu"]:
        inst["data"] = _arrays(inst.pop("columns"))
    d["gnss"] = _arrays(d["gnss"])
    d["onboard"] = _arrays(d["onboard"])
    return d


def _write_csv(table: Any, path: str, what: str) -> None:
    """A table -> CSV, every float at full precision (shortest round-trip), NaN as empty."""
    if isinstance(table, np.ndarray) and table.dtype.names is not None:
        items = [(n, table[n]) for n in table.dtype.names]
    elif hasattr(table, "columns") and hasattr(table, "to_numpy"):
        items = [(str(n), table[n].to_numpy()) for n in table.columns]
    elif isinstance(table, Mapping):
        items = list(table.items())
    else:
        raise TypeError(
            f"{what}: expected a path, a Solution, a DataFrame, a structured array or a dict, "
            f"got {type(table).__name__}"
        )
    cols = []
    for name, v in items:
        arr = np.asarray(v)
        if arr.dtype.kind in "fiu":
            cols.append(["" if not math.isfinite(x) else repr(float(x)) for x in arr.tolist()])
        else:
            cols.append([str(x) for x in arr.tolist()])
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(n for n, _ in items) + "\n")
        for row in zip(*cols):
            f.write(",".join(row) + "\n")


def evaluate(solution: Any, reference: Any, *, config: Any = None) -> Dict[str, Any]:
    """``navfuse evaluate --json``: the solution (a path or a table) scored against the
    reference (a path, KF-GINS ``.nav`` or CSV, or a table in the CSV vocabulary). ``config``
    (path, TOML or dict) gives the GNSS gate for the consistency figures."""
    with tempfile.TemporaryDirectory(prefix="navfuse-") as tmp:

        def as_path(t: Any, what: str) -> str:
            if isinstance(t, (str, os.PathLike)):
                return os.fspath(t)
            p = os.path.join(tmp, what + ".csv")
            _write_csv(t, p, what)
            return p

        cfg = None
        if config is not None:
            kind, value = _config(config)
            if kind == "path":
                cfg = value
            else:
                if kind == "json":
                    raise TypeError("evaluate: give config as a path or TOML text")
                cfg = os.path.join(tmp, "config.toml")
                with open(cfg, "w", encoding="utf-8") as f:
                    f.write(value)
        text = _navfuse.evaluate_files(
            as_path(solution, "solution"), as_path(reference, "reference"), cfg
        )
    return json.loads(text)


class Navigator:
    """The replay driven from your own loop: push IMU rows and GNSS epochs in time order (each
    GNSS epoch before the first IMU row at or after its time), then :meth:`solution`.

    The filter runs on a thread of its own while you push (the samples are queued, a full
    queue waits without the GIL); the pipeline is that of :func:`replay`, so the same rows
    pushed in that order give the same solution. Options as for :func:`replay`
    (``out_rate_hz`` is capped at the config's ``[imu] rate_hz``)."""

    def __init__(
        self,
        config: Any,
        *,
        smooth: bool = False,
        gnss_outages: Iterable[Sequence[float]] = (),
        start: Optional[float] = None,
        end: Optional[float] = None,
        out_rate_hz: Optional[float] = None,
    ) -> None:
        kind, value = _config(config)
        self._stream = _navfuse.Stream(
            kind,
            value,
            bool(smooth),
            _outages(gnss_outages),
            _opt_float("start", start),
            _opt_float("end", end),
            _opt_float("out_rate_hz", out_rate_hz),
        )

    def push_imu(self, t_s: float, gyro: Sequence[float], accel: Sequence[float]) -> None:
        """One IMU row: time (s), angular rate (rad/s, body x/y/z), specific force (m/s^2)."""
        self._stream.push_imu(float(t_s), [float(x) for x in gyro], [float(x) for x in accel])

    def push_gnss(
        self,
        t_s: float,
        lat_deg: float,
        lon_deg: float,
        height_m: float,
        *,
        vel_n_mps: Optional[Sequence[float]] = None,
        pos_std_m: Optional[Sequence[float]] = None,
        vel_std_mps: Optional[Sequence[float]] = None,
        fix_type: Optional[int] = None,
        num_sats: Optional[int] = None,
        hdop: Optional[float] = None,
        heading_deg: Optional[float] = None,
        heading_std_deg: Optional[float] = None,
    ) -> None:
        """One GNSS epoch: time (s), latitude and longitude (deg), ellipsoidal height (m), and
        the optional NED velocity (m/s), position and velocity std (m, m/s), fix quality, and
        dual-antenna heading and its std (deg)."""
        f3 = lambda v: None if v is None else [float(x) for x in v]
        f1 = lambda x: None if x is None else float(x)
        self._stream.push_gnss(
            float(t_s), float(lat_deg), float(lon_deg), float(height_m), f3(vel_n_mps), f3(pos_std_m),
            f3(vel_std_mps), fix_type, num_sats, f1(hdop), f1(heading_deg), f1(heading_std_deg),
        )

    def solution(self) -> Tuple[Solution, Dict[str, Any]]:
        """End the input and return (solution, summary); the navigator is then finished."""
        cols, summary = self._stream.finish()
        return _solution(cols), summary
