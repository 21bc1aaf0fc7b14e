"""Measured runs (jaxwheel/identify/data.py): CSV, Parquet and NetCDF files, missing samples, and errors
that name the file, the column and the row."""

import numpy as np
import pytest

import jaxwheel as jw
from jaxwheel import identify as idf
from jaxwheel.identify import synthetic as syn

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide")
BASE = syn.reference_wheel(mu_A=0.8, mu_S=0.6, sAdhesion=0.04, sSlide=0.12)
PARAM = idf.Parametrisation(NAMES, idf.base_values(BASE))


def test_csv_round_trip_and_missing_samples(tmp_path):
    t = np.linspace(0, 1, 5)
    w = np.array([1.0, np.nan, 3.0, 4.0, 5.0])
    path = idf.write_csv(tmp_path / "run.csv", t, {"w_roll": w, "v_0_x": t * 2})
    m = idf.read_measurements(path)
    np.testing.assert_allclose(m.times, t)
    assert np.isnan(m.signals["w_roll"][1]) and m.signals["w_roll"][2] == 3.0
    run = idf.Run("r", m, {}, jw.ConstantTorque(0.0), ("w_roll",))
    assert run.weight("w_roll") == pytest.approx(1 / np.nanvar(w))


@pytest.mark.parametrize(
    "text, match",
    [
        ("time,w_roll\n0,1\n0.1,abc\n", r"row 3, column 'w_roll': 'abc' is not a number"),
        ("time,w_rol\n0,1\n0.1,2\n", r"row 1, column 'w_rol': unknown signal"),
        ("w_roll\n0\n1\n", r"row 1: need exactly one time column"),
        ("time,w_roll\n0,1\n0,2\n", r"row 3, column 'time': 0.0 does not increase \(previous 0.0\)"),
        ("time,w_roll\n0,1\n0.1\n", r"row 3: 1 fields"),
        ("time,w_roll\n0,1\n,2\n", r"row 3, column 'time': missing"),
    ],
)
def test_bad_csv_names_file_column_and_row(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as e:
        idf.read_measurements(path)
    assert str(path) in str(e.value)


def test_netcdf_trajectory_file_is_read(tmp_path, reference_wheel):
    import xarray as xr

    ds = xr.Dataset(
        {"w_roll": ("time", np.arange(4.0)), "v_0": (("time", "component"), np.ones((4, 3)))},
        coords={"time": np.linspace(0, 0.3, 4)},
    )
    ds.to_netcdf(tmp_path / "run.nc", engine="h5netcdf")
    m = idf.read_measurements(tmp_path / "run.nc")
    assert set(m.signals) == {"w_roll", "v_0_x", "v_0_y", "v_0_z"}


def _parquet(path, columns: dict):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(columns), path)
    return path


def test_parquet_reads_like_csv(tmp_path):
    """The same run as CSV and as Parquet (float, integer, nullable and text columns) reads the same."""
    import pyarrow as pa

    t = np.linspace(0, 1, 5)  # binary fractions: the CSV's 10 digits are exact
    w = np.array([1.0, np.nan, 3.0, 4.5, 5.0])
    idf.write_csv(tmp_path / "run.csv", t, {"w_roll": w, "v_0_x": 2 * t, "f_n": np.array([1.0, 2, 3, 4, 5])})
    _parquet(
        tmp_path / "run.parquet",
        {
            "time": pa.array(t),
            "w_roll": pa.array([1.0, None, 3.0, 4.5, 5.0]),  # null = missing
            "v_0_x": pa.array([repr(float(x)) for x in 2 * t]),  # text column of numbers
            "f_n": pa.array([1, 2, 3, 4, 5], pa.int32()),
            "w_0": pa.array([[1.0, 0.0, 2.0]] * 4 + [None]),  # a vector: one list column
        },
    )
    a, b = idf.read_measurements(tmp_path / "run.csv"), idf.read_measurements(tmp_path / "run.parquet")
    assert list(a.signals) == ["w_roll", "v_0_x", "f_n"]
    assert list(b.signals) == ["w_roll", "v_0_x", "f_n", "w_0_x", "w_0_y", "w_0_z"]
    np.testing.assert_array_equal(b.times, a.times)
    for n in a.signals:
        np.testing.assert_array_equal(b.signals[n], a.signals[n])  # NaN where missing, in both
    for n, v in (("w_0_x", 1.0), ("w_0_y", 0.0), ("w_0_z", 2.0)):
        np.testing.assert_array_equal(b.signals[n], [v] * 4 + [np.nan])
    assert np.isnan(b.signals["w_roll"][1]) and b.source == str(tmp_path / "run.parquet")


@pytest.mark.parametrize(
    "columns, match",
    [
        (
            lambda pa: {"time": [0.0, 0.1, 0.2], "w_roll": ["1", "2", "fast"]},
            r"row 3, column 'w_roll': 'fast' is not a number",
        ),
        (
            lambda pa: {"time": [0.0, 0.1], "w_roll": pa.array([True, False])},
            r"column 'w_roll': type bool is not numeric",
        ),
        (
            lambda pa: {"w_roll": [0.0, 1.0]},
            r"need exactly one time column \('time' or 't'\), columns are \['w_roll'\]",
        ),
        (lambda pa: {"time": [0.0, 0.1], "w_rol": [0.0, 1.0]}, r"column 'w_rol': unknown signal"),
        (
            lambda pa: {"time": [0.0, 0.2, 0.1], "w_roll": [0.0, 1.0, 2.0]},
            r"row 3, column 'time': 0.1 does not increase",
        ),
        (lambda pa: {"time": [0.0, None, 0.2], "w_roll": [0.0, 1.0, 2.0]}, r"row 2, column 'time': missing"),
        (
            lambda pa: {"time": [0.0, 0.1], "v_0": pa.array([[1.0, 0, 0], [1.0, 0]])},
            r"row 2, column 'v_0': 2 components, a vector has 3",
        ),
        (
            lambda pa: {"time": [0.0, 0.1], "f_n": pa.array([[1.0], [2.0]])},
            r"column 'f_n': type list<.*double> is not numeric",
        ),
    ],
)
def test_bad_parquet_names_file_column_and_row(tmp_path, columns, match):
    import pyarrow as pa

    path = _parquet(tmp_path / "bad.parquet", columns(pa))
    with pytest.raises(ValueError, match=match) as e:
        idf.read_measurements(path)
    assert str(e.value).startswith(f"{path}: ")


def test_unreadable_parquet_file(tmp_path):
    path = tmp_path / "broken.parquet"
    path.write_text("time,w_roll\n0,1\n")
    with pytest.raises(ValueError, match="cannot read Parquet data file") as e:
        idf.read_measurements(path)
    assert str(e.value).startswith(f"{path}: ")
