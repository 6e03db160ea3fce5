"""The navfuse Python package against the navfuse CLI (issue 21).

The CLI binary is NAVFUSE_BIN, else the workspace's target/debug or target/release build."""

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import navfuse
from navfuse import _navfuse

ROOT = Path(__file__).resolve().parents[3]
SAMPLE = ROOT / "data" / "sample-car"
CONFIG = SAMPLE / "config.toml"


def cli_binary() -> Path:
    env = os.environ.get("NAVFUSE_BIN")
    if env:
        return Path(env)
    found = [p for p in (ROOT / "target" / "debug" / "navfuse", ROOT / "target" / "release" / "navfuse") if p.exists()]
    if not found:
        pytest.fail("no navfuse CLI build: run `cargo build -p navfuse` or set NAVFUSE_BIN")
    return max(found, key=lambda p: p.stat().st_mtime)


def read_csv(path) -> pd.DataFrame:
    # Read as text, then numpy's exact (correctly rounded) conversion: every value as Rust's
    # parser reads it; an empty cell is NaN.
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    for c in df.columns:
        if c != "status":
            df[c] = df[c].replace("", "nan").to_numpy().astype(np.float64)
    return df


@pytest.fixture(scope="module")
def sample():
    imu = read_csv(SAMPLE / "imu.csv.gz")
    gnss = read_csv(SAMPLE / "gnss.csv")
    return imu, gnss


@pytest.fixture(scope="module")
def cli_solution(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "solution.csv"
    subprocess.run(
        [str(cli_binary()), "-q", "replay", "--config", str(CONFIG), "--imu", str(SAMPLE / "imu.csv.gz"),
         "--gnss", str(SAMPLE / "gnss.csv"), "--out", str(out), "--out-rate", "10"],
        check=True, capture_output=True, timeout=300,
    )
    return read_csv(out)


def assert_same(sol: "navfuse.Solution", ref: pd.DataFrame):
    assert list(sol.keys()) == list(ref.columns)
    n = len(ref)
    for name in ref.columns:
        got = sol[name]
        assert len(got) == n, name
        if name == "status":
            assert list(got) == list(ref[name].astype(str)), name
            continue
        want = ref[name].to_numpy(dtype=float)
        assert np.array_equal(np.isnan(got), np.isnan(want)), f"{name}: empty cells differ"
        ok = ~np.isnan(want)
        diff = np.max(np.abs(got[ok] - want[ok]), initial=0.0)
        assert diff <= 1e-12, f"{name}: differs by {diff}"


def test_replay_equals_cli(sample, cli_solution):
    imu, gnss = sample
    sol, summary = navfuse.replay(imu, gnss, CONFIG, out_rate_hz=10)
    assert len(cli_solution) > 1000
    assert_same(sol, cli_solution)
    assert summary["rows"] == len(cli_solution)
    assert summary["stats"]["gnss_pos_used"] > 100
    assert summary["warnings"] == []
    assert "solution rows" in summary["text"]
    df = sol.to_pandas()
    assert list(df.columns) == list(cli_solution.columns) and len(df) == len(cli_solution)


def test_every_input_kind_gives_the_same_solution(sample):
    imu, gnss = sample
    imu, gnss = imu.iloc[:12000], gnss[gnss["t_s"] <= 120.0]
    config_text = CONFIG.read_text()
    ref, _ = navfuse.replay(imu, gnss, str(CONFIG))
    as_dict = lambda df: {c: df[c].to_numpy() for c in df.columns}
    as_struct = lambda df: df.to_records(index=False)
    for imu_in, gnss_in, cfg in [
        (as_dict(imu), as_dict(gnss), config_text),
        (as_struct(imu), as_struct(gnss), CONFIG),
        (as_dict(imu), as_struct(gnss), {"imu": {"gyro_arw_deg_per_sqrt_h": 0.3, "accel_vrw_mps_per_sqrt_h": 0.1,
                                                 "gyro_bias_std_dph": 2.0, "gyro_bias_corr_time_s": 300.0,
                                                 "accel_bias_std_mps2": 0.0002, "accel_bias_corr_time_s": 300.0,
                                                 "gyro_bias_initial_std_dph": 20.0, "accel_bias_initial_std_mps2": 0.1,
                                                 "rate_hz": 100.0},
                                         "gnss": {"pos_std_m": [1.5, 1.5, 3.0], "vel_std_mps": [0.1, 0.1, 0.15]}}),
    ]:
        sol, _ = navfuse.replay(imu_in, gnss_in, cfg)
        assert set(sol) == set(ref)
        for k in ref:
            if k == "status":
                assert list(sol[k]) == list(ref[k])
            else:
                np.testing.assert_array_equal(sol[k], ref[k], err_msg=k)
    assert len(ref["time_s"]) > 5000


def test_inputs_are_read_in_place_and_every_layout_agrees(sample):
    """Float64 columns and packed float64 records reach the native code without a copy (the
    arrays it reads share the caller's memory); every other layout (padded records, a field
    of another dtype, a strided slice, big-endian, integers) is converted and gives the same
    solution, bit for bit."""
    from navfuse import _columns

    imu, gnss = sample
    imu, gnss = imu.iloc[:12000], gnss[gnss["t_s"] <= 120.0]
    as_dict = lambda df: {c: np.ascontiguousarray(df[c].to_numpy(dtype=np.float64)) for c in df.columns}
    ref, _ = navfuse.replay(as_dict(imu), as_dict(gnss), CONFIG)
    assert len(ref["time_s"]) > 1000

    d = as_dict(imu)
    for (name, arr, start, stride), src in zip(_columns(d, "imu"), d.values()):
        assert arr is src and (start, stride) == (0, 1), name
    rec = imu.to_records(index=False)
    assert rec.dtype.itemsize == 8 * len(imu.columns)
    cols = _columns(rec, "imu")
    assert all(np.shares_memory(a, rec) and stride == len(imu.columns) for _, a, _, stride in cols)
    assert [start for _, _, start, _ in cols] == list(range(len(imu.columns)))

    def padded(df):  # records of 8 bytes more than their fields, the fields in reverse order
        names = list(df.columns)
        k = len(names)
        dt = np.dtype({"names": names, "formats": ["<f8"] * k,
                       "offsets": [8 * (k - i) for i in range(k)], "itemsize": 8 * (k + 1)})
        out = np.zeros(len(df), dtype=dt)
        for n in names:
            out[n] = df[n].to_numpy()
        return out

    def mixed(df):  # one field of float32 beside float64 ones: converted field by field
        r = df.to_records(index=False)
        return r.astype([(n, "<f4" if i == len(df.columns) - 1 else "<f8") for i, n in enumerate(df.columns)])

    imu_mixed = mixed(imu)
    gnss_ints = as_dict(gnss)
    gnss_ints["t_s"] = gnss_ints["t_s"].astype(">f8")  # big-endian
    assert np.array_equal(gnss_ints["std_d"], np.round(gnss_ints["std_d"]))
    gnss_ints["std_d"] = gnss_ints["std_d"].astype(np.int64)  # whole numbers as integers
    imu_strided = {c: np.repeat(v, 2)[::2] for c, v in as_dict(imu).items()}
    assert not imu_strided["t_s"].flags.c_contiguous
    # Unaligned float64 (one byte into a buffer): converted, never read where it lies.
    unaligned = np.frombuffer(b"\0" + imu_strided["gyro_x"].tobytes(), dtype=np.float64, offset=1)
    assert not unaligned.flags.aligned
    imu_strided["gyro_x"] = unaligned
    # Packed records one byte into a buffer: not aligned for float64, read field by field.
    shifted = np.frombuffer(b"\0" + rec.tobytes(), dtype=rec.dtype, offset=1)
    assert _columns(shifted, "imu")[0][3] == 1
    for imu_in, gnss_in in [(padded(imu), padded(gnss)), (imu_strided, gnss_ints),
                            (rec, gnss.to_records(index=False)), (shifted, gnss)]:
        sol, _ = navfuse.replay(imu_in, gnss_in, CONFIG)
        assert list(sol) == list(ref)
        for k in ref:
            if k == "status":
                assert list(sol[k]) == list(ref[k])
            else:
                np.testing.assert_array_equal(sol[k], ref[k], err_msg=k)
    # A float32 field among float64 ones: converted, as the same values given as float64.
    sol, _ = navfuse.replay(imu_mixed, gnss, CONFIG)
    want, _ = navfuse.replay({n: imu_mixed[n].astype(np.float64) for n in imu_mixed.dtype.names}, gnss, CONFIG)
    for k in want:
        if k != "status":
            np.testing.assert_array_equal(sol[k], want[k], err_msg=k)


def test_options_match_the_cli(sample, tmp_path):
    imu, gnss = sample
    imu, gnss = imu.iloc[:20000], gnss[gnss["t_s"] <= 200.0]
    imu_p, gnss_p, out = tmp_path / "imu.csv", tmp_path / "gnss.csv", tmp_path / "sol.csv"
    imu.to_csv(imu_p, index=False, float_format="%.17g")
    gnss.to_csv(gnss_p, index=False, float_format="%.17g")
    subprocess.run(
        [str(cli_binary()), "-q", "replay", "--config", str(CONFIG), "--imu", str(imu_p), "--gnss", str(gnss_p),
         "--out", str(out), "--out-rate", "5", "--start", "10", "--end", "190", "--gnss-outage", "120:30",
         "--smooth"],
        check=True, capture_output=True, timeout=300,
    )
    sol, summary = navfuse.replay(imu, gnss, CONFIG, out_rate_hz=5, start=10, end=190, gnss_outages=[(120, 30)],
                                  smooth=True)
    assert_same(sol, read_csv(out))
    assert summary["gnss_excluded"] > 30


def small_inputs(sample):
    imu, gnss = sample
    return imu.iloc[:3000].copy(), gnss[gnss["t_s"] <= 30.0].copy()


def test_missing_column_raises(sample):
    imu, gnss = small_inputs(sample)
    with pytest.raises(navfuse.NavfuseError, match=r"imu: missing column\(s\) gyro_y"):
        navfuse.replay(imu.drop(columns=["gyro_y"]), gnss, CONFIG)
    with pytest.raises(navfuse.NavfuseError, match=r"gnss: missing column\(s\) lat_deg"):
        navfuse.replay(imu, gnss.drop(columns=["lat_deg"]), CONFIG)


def test_nan_time_raises(sample):
    imu, gnss = small_inputs(sample)
    imu.loc[100, "t_s"] = np.nan
    with pytest.raises(navfuse.NavfuseError, match=r"imu: row 100: t_s is NaN"):
        navfuse.replay(imu, gnss, CONFIG)


def test_wrong_types_raise(sample):
    imu, gnss = small_inputs(sample)
    bad = imu.copy()
    bad["gyro_x"] = bad["gyro_x"].astype(str)
    with pytest.raises(TypeError, match=r"imu: column gyro_x has dtype"):
        navfuse.replay(bad, gnss, CONFIG)
    with pytest.raises(TypeError, match=r"expected a numpy structured array"):
        navfuse.replay([1, 2, 3], gnss, CONFIG)
    with pytest.raises(TypeError, match=r"config: expected"):
        navfuse.replay(imu, gnss, 42)
    with pytest.raises(navfuse.NavfuseError, match="same length|rows"):
        navfuse.replay({"t_s": [0.0, 1.0], "gyro_x": [0.0]}, gnss, CONFIG)


def test_bad_config_raises_with_the_cli_message(sample):
    imu, gnss = small_inputs(sample)
    with pytest.raises(navfuse.NavfuseError, match="no_such_key"):
        navfuse.replay(imu, gnss, "[imu]\nno_such_key = 1\n")
    with pytest.raises(navfuse.NavfuseError, match="not before"):
        navfuse.replay(imu, gnss, CONFIG, start=20, end=10)
    with pytest.raises(navfuse.NavfuseError, match="out-rate"):
        navfuse.replay(imu, gnss, CONFIG, out_rate_hz=-1)


def test_the_gil_is_released(sample):
    imu, gnss = sample
    imu_c = navfuse._columns(imu, "imu")
    gnss_c = navfuse._columns(gnss, "gnss")
    result = {}

    def run():
        t0 = time.perf_counter()
        result["out"] = _navfuse.replay_tables(imu_c, gnss_c, None, "path", str(CONFIG), False, [], None, None, 10.0)
        result["wall"] = time.perf_counter() - t0

    th = threading.Thread(target=run)
    spins = 0
    th.start()
    while th.is_alive():
        spins += 1
    th.join()
    assert result["out"][1]["rows"] > 1000
    # With the GIL held for the whole run this loop could not advance at all while it ran.
    assert result["wall"] > 0.05
    assert spins > 10_000, f"only {spins} loop turns in {result['wall']:.2f} s"


def test_evaluate_equals_the_cli(sample, tmp_path):
    imu, gnss = sample
    sol, _ = navfuse.replay(imu, gnss, CONFIG, out_rate_hz=10)
    score = navfuse.evaluate(sol, SAMPLE / "truth.csv")
    out = tmp_path / "sol.csv"
    subprocess.run(
        [str(cli_binary()), "-q", "replay", "--config", str(CONFIG), "--imu", str(SAMPLE / "imu.csv.gz"),
         "--gnss", str(SAMPLE / "gnss.csv"), "--out", str(out), "--out-rate", "10"],
        check=True, capture_output=True, timeout=300,
    )
    want = subprocess.run(
        [str(cli_binary()), "evaluate", "--json", "--solution", str(out), "--reference", str(SAMPLE / "truth.csv")],
        check=True, capture_output=True, timeout=300, text=True,
    ).stdout
    assert score == json.loads(want)
    assert score == navfuse.evaluate(out, SAMPLE / "truth.csv")


def shared_data() -> Path:
    """The reference data beside the checkout; skipped visibly when absent, a failure when
    NAVFUSE_REQUIRE_DATA (set by .ci/run) or CI is set (as tests/common does)."""
    p = ROOT.parent / "shared" / "data"
    if p.is_dir():
        return p
    if os.environ.get("NAVFUSE_REQUIRE_DATA") or os.environ.get("CI"):
        pytest.fail("../shared/data not found, and CI must not skip the tests that need it")
    pytest.skip("skipped: ../shared/data not found")


@pytest.mark.parametrize("name,ext", [("px4_sitl_mission", "ulg"), ("ap_copter_cuavv5_a", "bin")])
def test_replay_log_equals_cli(tmp_path, name, ext):
    log = shared_data() / "logs" / name / f"{name}.{ext}"
    out = tmp_path / "sol.csv"
    subprocess.run([str(cli_binary()), "-q", "replay", str(log), "--out", str(out), "--out-rate", "10"],
                   check=True, capture_output=True, timeout=300)
    sol, summary = navfuse.replay_log(log, out_rate_hz=10)
    assert_same(sol, read_csv(out))
    assert summary["rows"] == len(sol["time_s"]) > 100
    data = navfuse.read_log(log)
    assert data["format"] and data["imu"]
    imu = max(data["imu"], key=lambda i: i["rate_hz"])
    assert len(imu["data"]["time_s"]) >= summary["imu_read"] > 100
    assert np.isfinite(imu["data"]["gyro_x"][1:]).mean() > 0.99
    assert len(data["gnss"]["time_s"]) > 10 and len(data["onboard"]["lat_deg"]) > 10
    lat = data["onboard"]["lat_deg"]
    assert np.all(np.abs(lat[np.isfinite(lat)]) <= 90.0)


def test_replay_log_errors_like_the_cli(tmp_path):
    bad = tmp_path / "corrupt.ulg"
    bad.write_bytes(b"ULog\x01\x12\x35" + bytes(range(256)) * 4)
    cli = subprocess.run([str(cli_binary()), "-q", "replay", str(bad), "--out", str(tmp_path / "o.csv")],
                         capture_output=True, timeout=60, text=True)
    assert cli.returncode != 0
    with pytest.raises(navfuse.NavfuseError) as e:
        navfuse.replay_log(bad)
    assert cli.stderr.strip() == "error: " + str(e.value)


def push_all(nav, imu: pd.DataFrame, gnss: pd.DataFrame):
    """Push the rows in the order replay merges files: each GNSS epoch before the first IMU
    row at or after its time (epochs after the last IMU row have nothing to land on)."""
    g = gnss.to_dict("list")
    cols = ["vel_n", "vel_e", "vel_d"], ["std_n", "std_e", "std_d"], ["std_vn", "std_ve", "std_vd"]
    k = 0
    for row in imu.itertuples(index=False):
        while k < len(g["t_s"]) and g["t_s"][k] <= row.t_s:
            vel, pos_std, vel_std = ([g[c][k] for c in cs] for cs in cols)
            nav.push_gnss(g["t_s"][k], g["lat_deg"][k], g["lon_deg"][k], g["height_m"][k],
                          vel_n_mps=vel, pos_std_m=pos_std, vel_std_mps=vel_std)
            k += 1
        nav.push_imu(row.t_s, (row.gyro_x, row.gyro_y, row.gyro_z), (row.accel_x, row.accel_y, row.accel_z))


@pytest.mark.parametrize("options", [{"out_rate_hz": 10}, {"out_rate_hz": 5, "gnss_outages": [(200, 40)], "smooth": True}])
def test_navigator_equals_replay(sample, options):
    imu, gnss = sample
    imu, gnss = imu.iloc[:40000], gnss[gnss["t_s"] <= 400.0]
    want, want_summary = navfuse.replay(imu, gnss, CONFIG, **options)
    nav = navfuse.Navigator(CONFIG, **options)
    push_all(nav, imu, gnss)
    got, summary = nav.solution()
    assert list(got) == list(want) and len(want["time_s"]) > 1000
    for k in want:
        if k == "status":
            assert list(got[k]) == list(want[k])
        else:
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    assert summary["stats"] == want_summary["stats"]
    with pytest.raises(navfuse.NavfuseError, match="finished"):
        nav.push_imu(1e9, (0, 0, 0), (0, 0, -9.8))


def test_navigator_bad_input():
    nav = navfuse.Navigator(CONFIG)
    with pytest.raises(navfuse.NavfuseError, match="finite"):
        nav.push_imu(float("nan"), (0, 0, 0), (0, 0, -9.8))
    with pytest.raises(navfuse.NavfuseError, match="3 values"):
        nav.push_imu(0.0, (0, 0), (0, 0, -9.8))
    with pytest.raises(navfuse.NavfuseError, match="no IMU sample|IMU"):
        nav.solution()


def test_navigator_takes_the_heading_as_the_csv_reader_does():
    """The dual-antenna heading (issue 24) by the gnss.csv columns' rule: a std needs a
    heading and must be positive."""
    nav = navfuse.Navigator(CONFIG)
    nav.push_gnss(0.0, 45.0, 7.0, 300.0, heading_deg=12.0, heading_std_deg=0.3)
    with pytest.raises(navfuse.NavfuseError, match="heading_std_deg without heading_deg"):
        nav.push_gnss(1.0, 45.0, 7.0, 300.0, heading_std_deg=0.3)
    with pytest.raises(navfuse.NavfuseError, match="must be positive"):
        nav.push_gnss(2.0, 45.0, 7.0, 300.0, heading_deg=12.0, heading_std_deg=-1.0)


def cli_batch_table(logs, out_dir):
    """`navfuse replay LOG... --out-dir DIR`'s table: log -> its printed fields."""
    p = subprocess.run([str(cli_binary()), "-q", "replay", *map(str, logs), "--out-dir", str(out_dir)],
                       capture_output=True, timeout=300, text=True)
    rows = {}
    for line in p.stdout.splitlines()[1:]:
        if line.startswith("warning: "):
            continue
        log, rest = line.split(None, 1)
        rows[log] = rest.strip()
    return rows


def test_fleet_on_a_two_worker_local_cluster(tmp_path):
    from navfuse import fleet
    import pyarrow.parquet as pq

    logs = sorted(str(p) for p in (shared_data() / "logs").glob("*/*") if p.suffix in (".ulg", ".bin", ".tlog"))
    assert len(logs) >= 10
    corrupt = tmp_path / "corrupt.ulg"
    corrupt.write_bytes(b"ULog\x01\x12\x35" + bytes(range(256)) * 4)
    logs.append(str(corrupt))
    df = fleet.replay_many(logs, out_dir=tmp_path / "fleet", out_rate_hz=None, n_workers=2)
    assert len(df) == len(logs) and list(df["log"]) == logs
    summary = pq.read_table(tmp_path / "fleet" / "summary.parquet").to_pandas()
    assert list(summary["log"]) == logs
    want = cli_batch_table(logs, tmp_path / "cli")
    for r in df.itertuples(index=False):
        if not pd.isna(r.error):
            assert want[r.log] == "error: " + r.error
            continue
        agree = "-" if r.vs_onboard_m is None or np.isnan(r.vs_onboard_m) else f"{r.vs_onboard_m:.3f}"
        got = f"{r.duration_s:.1f} {int(r.imu_samples)} {int(r.gnss_used)} {int(r.gnss_rejected)} {agree}"
        assert " ".join(want[r.log].split()) == got, r.log
        sol = pq.read_table(r.solution).to_pandas()
        assert len(sol) > 10 and "lat_deg" in sol.columns
    assert df.loc[df["log"] == str(corrupt), "error"].iloc[0]
    assert df["error"].isna().sum() == len(logs) - 1


class Crash(BaseException):
    """What a Rust panic is in Python (pyo3's PanicException): not an `Exception`, so the
    task itself fails, past `replay_one`'s own error row."""


def test_a_task_that_fails_is_its_row_and_the_batch_goes_on(tmp_path, monkeypatch):
    from navfuse import fleet
    import pyarrow.parquet as pq

    logs = [str(shared_data() / "logs" / n) for n in (
        "ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin", "px4_sitl_groundtruth/px4_sitl_groundtruth.ulg")]
    real = fleet.replay_one

    def crashing(path, *args):
        if path == logs[0]:
            raise Crash("a panic in the replay")
        return real(path, *args)

    monkeypatch.setattr(fleet, "replay_one", crashing)
    df = fleet.replay_many(logs + [logs[0]], out_dir=tmp_path / "fleet", n_workers=2)
    assert list(df["log"]) == logs + [logs[0]]
    for k in (0, 2):
        assert df["error"].iloc[k].startswith("task failed: a panic in the replay"), df["error"].iloc[k]
        assert pd.isna(df["imu_samples"].iloc[k]) and pd.isna(df["solution"].iloc[k])
    assert pd.isna(df["error"].iloc[1]) and df["imu_samples"].iloc[1] > 100
    assert len(pq.read_table(df["solution"].iloc[1])) > 10
    assert pq.read_table(tmp_path / "fleet" / "summary.parquet").num_rows == 3


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_the_fleet_cluster_runs_with_its_settings(processes):
    """`fleet.local_cluster`: the scheduler and the workers (threads of this process, or
    processes started by nannies) run with `LOCAL_CLUSTER_CONFIG`, not Dask's defaults: no
    work stealing, no profiler; worker threads have no memory limit to pause on."""
    import dask
    from dask.distributed import Client
    from navfuse import fleet

    def settings():
        return {k: dask.config.get(k) for k in fleet.LOCAL_CLUSTER_CONFIG}

    def callbacks(dask_worker):
        return {k: pc.callback_time for k, pc in dask_worker.periodic_callbacks.items()}

    with fleet.local_cluster(2, processes=processes) as cluster, Client(cluster) as client:
        # The scheduler (and the nannies) live in this process: they read the settings when
        # they were made, which their periodic callbacks show (milliseconds).
        sched = cluster.scheduler
        assert "stealing" not in sched.extensions
        assert sched.periodic_callbacks["tick"].callback_time == 250
        assert sched.periodic_callbacks["monitor"].callback_time == 5000
        workers = client.run(callbacks)
        assert len(workers) == 2 and all(n == 1 for n in client.nthreads().values())
        for got in workers.values():
            assert got["tick"] == 250 and got["monitor"] == 5000 and "profile" not in got
        if processes:
            for got in client.run(settings).values():
                assert got == fleet.LOCAL_CLUSTER_CONFIG
            for nanny in cluster.workers.values():
                assert nanny.periodic_callbacks["memory_monitor"].callback_time == 1000
                assert nanny.periodic_callbacks["tick"].callback_time == 250
        else:
            assert all(w.memory_manager.memory_limit is None for w in cluster.workers.values())
            assert all("memory_monitor" not in got for got in workers.values())
    assert settings() != fleet.LOCAL_CLUSTER_CONFIG  # this process's config is left as it was


def test_fleet_table_equals_the_rust_batch_table(tmp_path):
    """The fleet's summary.parquet and `navfuse replay LOG... --out-dir DIR`'s DIR/summary.parquet
    (and DIR/summary.csv): the same columns and types, and row for row the same values; each
    `solution` names its own path's file (Parquet here, CSV there), with the same rows."""
    from navfuse import fleet
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    names = ["px4_sitl_mission/px4_sitl_mission.ulg", "ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin",
             "ap_quadplane_sitl_tlog/ap_quadplane_sitl_tlog.tlog"]
    logs = [str(shared_data() / "logs" / n) for n in names]
    corrupt = tmp_path / "corrupt.ulg"
    corrupt.write_bytes(b"ULog\x01\x12\x35" + bytes(range(256)) * 4)
    logs.append(str(corrupt))
    # Worker processes here (the other fleet test runs the default, threads).
    fleet.replay_many(logs, out_dir=tmp_path / "fleet", n_workers=2, processes=True)
    p = subprocess.run([str(cli_binary()), "-q", "replay", *logs, "--out-dir", str(tmp_path / "cli")],
                       capture_output=True, timeout=300, text=True)
    assert p.returncode == 0, p.stderr
    py = pq.read_table(tmp_path / "fleet" / "summary.parquet")
    rs = pq.read_table(tmp_path / "cli" / "summary.parquet")
    assert py.schema.names == rs.schema.names == fleet.COLUMNS
    assert [f.type for f in py.schema] == [f.type for f in rs.schema]
    rs_csv = pd.read_csv(tmp_path / "cli" / "summary.csv", keep_default_na=False, na_values={
        c: [""] for c in fleet.COLUMNS if c != "warnings"})
    assert list(rs_csv.columns) == fleet.COLUMNS
    py_rows, rs_rows = py.to_pylist(), rs.to_pylist()
    assert len(py_rows) == len(rs_rows) == len(logs)
    for k, (a, b) in enumerate(zip(py_rows, rs_rows)):
        assert a["log"] == b["log"] == logs[k]
        for c in fleet.COLUMNS:
            if c == "solution":
                continue
            assert a[c] == b[c], (logs[k], c, a[c], b[c])  # floats equal to the bit, nulls None
            want = rs_csv.iloc[k][c]
            assert (pd.isna(want) and b[c] is None) or want == b[c], (logs[k], c, want, b[c])
        assert (a["solution"] is None) == (b["solution"] is None) == (a["error"] is not None)
        if a["solution"] is not None:
            sol_py = pq.read_table(a["solution"])
            sol_rs = pacsv.read_csv(b["solution"], convert_options=pacsv.ConvertOptions(
                column_types={"status": "string"}, strings_can_be_null=False))
            assert sol_py.num_rows == sol_rs.num_rows > 10
            assert sol_py.equals(sol_rs), logs[k]
    assert rs_rows[-1]["error"] and "corrupt.ulg" in rs_rows[-1]["error"]
    assert all(r["error"] is None for r in rs_rows[:-1])
