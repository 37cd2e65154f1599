"""Results files: exact round trip, overwrite protection, atomic writes, damaged and
foreign files, the CSV summary."""

import csv
import os
import pickle

import numpy as np
import pytest
import xarray as xr

from synthetic import synthetic_run, synthetic_sweep
from tgear.io import results
from tgear.io.results import ResultsError, load_results, save_results, write_summary_csv

SPEEDS = np.linspace(1000.0, 9000.0, 9)


@pytest.fixture(scope="module")
def run():
    return synthetic_run(steps_per_mesh=8)


@pytest.fixture(scope="module")
def sweep():
    """A helix-angle grid sweep with one failed speed."""
    return synthetic_sweep(SPEEDS, helix_angles_deg=[0.0, 10.0], failed_speeds=[SPEEDS[3]],
                           steps_per_mesh=8)


def _assert_same(loaded, original):
    xr.testing.assert_identical(loaded, original)
    for name in original.variables:  # identical() lets '<U' pass for object: check dtypes too
        assert loaded[name].dtype == original[name].dtype, name
    assert list(loaded.data_vars) == list(original.data_vars)
    assert set(loaded.attrs) == set(original.attrs)
    for key, value in original.attrs.items():  # plain Python scalars, str or 1-D arrays back
        got = loaded.attrs[key]
        assert type(got) in (int, float, str, bool, np.ndarray), key
        assert isinstance(got, np.ndarray) == isinstance(value, (np.ndarray, list, tuple)), key
        assert isinstance(got, str) == isinstance(value, str), key


def test_single_run_round_trip(run, tmp_path):
    path = save_results(run, tmp_path / "run.nc")
    assert path.stat().st_mode & 0o777 == results._file_mode()  # not mkstemp's 0o600
    loaded = load_results(path)
    _assert_same(loaded, run)
    assert loaded["bearing"].values.tolist() == ["B1", "B2", "B3", "B4"]
    assert loaded["harmonic"].dtype == np.int64
    assert loaded.attrs["config_toml"] == run.attrs["config_toml"]
    assert isinstance(loaded.attrs["teeth_pinion"], int)
    np.testing.assert_array_equal(loaded.attrs["clearance_m"], run.attrs["clearance_m"])
    assert "β" in loaded.attrs["title"]  # non-ASCII text survives


def test_sweep_with_failed_speed_round_trip(sweep, tmp_path):
    path = save_results(sweep, tmp_path / "sweep.nc")
    loaded = load_results(path)
    _assert_same(loaded, sweep)
    status = loaded["status"].sel(helix_angle_deg=0.0).values
    assert status.tolist().count("failed") == 1 and status[3] == "failed"
    assert loaded["message"].values[3, 0] == sweep["message"].values[3, 0] != ""
    assert np.isnan(loaded["dynamic_coefficient"].values[3]).all()
    np.testing.assert_array_equal(loaded.attrs["critical_speeds_rpm"], sweep.attrs["critical_speeds_rpm"])


def test_string_parameter_dimension_round_trip(tmp_path):
    ds = synthetic_sweep(SPEEDS[:3], bearing_models=["linear", "nonlinear"], steps_per_mesh=8)
    save_results(ds, tmp_path / "models.nc")
    loaded = load_results(tmp_path / "models.nc")
    _assert_same(loaded, ds)
    assert loaded["bearing_model"].values.tolist() == ["linear", "nonlinear"]


def test_types_netcdf3_lacks_are_restored(tmp_path):
    ds = xr.Dataset(
        {"flag": ("k", np.array([True, False, True])),
         "big": ("k", np.array([1, 2**40, -3], dtype=np.int64)),
         "small": ("k", np.array([1, 2, 3], dtype=np.int64)),
         "u8": ("k", np.array([0, 200, 255], dtype=np.uint8)),
         "f32": ("k", np.array([1.5, np.nan, -2.0], dtype=np.float32)),
         "empty_text": ("k", np.array(["", "", ""])),
         "text": ("k", np.array(["a", "µ-line\nsecond", ""]))},
        coords={"k": np.array([10, 20, 30])},
        attrs={"yes": True, "no": np.bool_(False), "huge": 2**40, "one": [7.5e-5],
               "none_yet": [], "ints": [1, 2, 3], "f": np.float32(0.25), "text": "ä\nb"},
    )
    with pytest.warns(UserWarning, match="no units"):
        save_results(ds, tmp_path / "types.nc")
    loaded = load_results(tmp_path / "types.nc")
    for name in ds.variables:
        assert loaded[name].dtype == ds[name].dtype, name
        np.testing.assert_array_equal(loaded[name].values, ds[name].values)
    a = loaded.attrs
    assert a["yes"] is True and a["no"] is False and a["huge"] == 2**40
    assert isinstance(a["one"], np.ndarray) and a["one"].tolist() == [7.5e-5]
    assert isinstance(a["none_yet"], np.ndarray) and a["none_yet"].size == 0
    assert a["ints"].dtype == np.int64 and a["ints"].tolist() == [1, 2, 3]
    assert a["f"] == 0.25 and a["text"] == "ä\nb"


def test_units_and_long_names_filled_in(run, tmp_path):
    bare = run.copy()
    for name in bare.variables:
        bare[name].attrs = {}
    before = {n: dict(bare[n].attrs) for n in bare.variables}
    save_results(bare, tmp_path / "bare.nc")
    assert {n: dict(bare[n].attrs) for n in bare.variables} == before  # input untouched
    loaded = load_results(tmp_path / "bare.nc")
    for name in loaded.variables:
        attrs = loaded[name].attrs
        assert attrs["long_name"], name
        if loaded[name].dtype.kind == "U":
            assert "units" not in attrs, name  # labels have no unit
        else:
            assert attrs["units"] == results.METADATA[name][0], name
    assert loaded["bearing_reaction"].attrs["units"] == "N"
    assert loaded["journal_position"].attrs["units"] == "m"
    assert loaded["time"].attrs["units"] == "s"


def test_existing_units_are_kept(run, tmp_path):
    ds = run.copy()
    ds["mesh_force"].attrs = {"units": "kN", "long_name": "custom"}
    save_results(ds, tmp_path / "kn.nc")
    assert load_results(tmp_path / "kn.nc")["mesh_force"].attrs == {"units": "kN", "long_name": "custom"}


def test_refuses_to_overwrite_without_force(run, tmp_path):
    path = tmp_path / "run.nc"
    save_results(run, path)
    first = path.read_bytes()
    other = run.assign_attrs(title="second")
    with pytest.raises(FileExistsError, match="force=True") as info:
        save_results(other, path)
    assert str(path) in str(info.value)
    assert path.read_bytes() == first
    save_results(other, path, force=True)
    assert load_results(path).attrs["title"] == "second"
    assert sorted(os.listdir(tmp_path)) == ["run.nc"]


def test_failed_write_leaves_no_partial_file(run, tmp_path, monkeypatch):
    def write_half_then_fail(fh, data):
        fh.write(bytes(data[: len(data) // 2]))
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(results, "_write_all", write_half_then_fail)
    path = tmp_path / "run.nc"
    with pytest.raises(OSError, match="disk full"):
        save_results(run, path)
    assert os.listdir(tmp_path) == []  # neither the target nor the temporary file

    monkeypatch.undo()
    save_results(run, path)
    before = path.read_bytes()
    monkeypatch.setattr(results, "_write_all", write_half_then_fail)
    with pytest.raises(OSError):
        save_results(run.assign_attrs(title="new"), path, force=True)
    assert path.read_bytes() == before  # the old file is intact
    assert os.listdir(tmp_path) == ["run.nc"]


def test_unstorable_attributes_are_refused_before_writing(run, tmp_path):
    ds = run.assign_attrs(options={"a": 1}, names=["B1", "B2"])
    with pytest.raises(ResultsError) as info:
        save_results(ds, tmp_path / "bad.nc")
    assert "'options'" in str(info.value) and "'names'" in str(info.value)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.02, 0.5, 0.999])
def test_truncated_file_raises_results_error(run, tmp_path, fraction):
    good = tmp_path / "good.nc"
    save_results(run, good)
    data = good.read_bytes()
    cut = tmp_path / "cut.nc"
    cut.write_bytes(data[: int(fraction * len(data))] if fraction < 0.999 else data[:-1])
    with pytest.raises(ResultsError, match="cut.nc"):
        load_results(cut)


@pytest.mark.parametrize("content, why", [
    (b"\x89PNG\r\n\x1a\n" + bytes(100), "signature"),
    (b"speed_rpm,R\n1000,1.1\n", "signature"),
    (b"\x89HDF\r\n\x1a\n" + bytes(100), "HDF5"),
    (pickle.dumps({"a": 1}), "signature"),
])
def test_foreign_files_raise_results_error(tmp_path, content, why):
    path = tmp_path / "foreign.nc"
    path.write_bytes(content)
    with pytest.raises(ResultsError, match=why) as info:
        load_results(path)
    assert "foreign.nc" in str(info.value)


def test_netcdf_from_another_program_is_refused(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", [1.0, 2.0])}).to_netcdf(path, engine="scipy")
    with pytest.raises(ResultsError, match="not a tgear results file"):
        load_results(path)


def test_newer_format_is_refused(run, tmp_path, monkeypatch):
    monkeypatch.setattr(results, "FORMAT_VERSION", 99)
    save_results(run, tmp_path / "future.nc")
    monkeypatch.undo()
    with pytest.raises(ResultsError, match="format 99"):
        load_results(tmp_path / "future.nc")


def test_loading_unpickles_nothing(run, tmp_path, monkeypatch):
    save_results(run, tmp_path / "run.nc")

    def forbidden(*args, **kwargs):
        raise AssertionError("pickle used while loading results")

    monkeypatch.setattr(pickle, "load", forbidden)
    monkeypatch.setattr(pickle, "loads", forbidden)
    xr.testing.assert_identical(load_results(tmp_path / "run.nc"), run)


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_results(tmp_path / "nope.nc")


def _read_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_summary_csv_of_a_grid_sweep(sweep, tmp_path):
    path = write_summary_csv(sweep, tmp_path / "summary.csv")
    rows = _read_csv(path)
    assert len(rows) == len(SPEEDS) * 2
    assert list(rows[0]) == (["speed_rpm", "helix_angle_deg", "R"]
                             + [f"B{i}_rms_N" for i in range(1, 5)]
                             + [f"B{i}_rms_dynamic_N" for i in range(1, 5)]
                             + ["contact_loss_max", "status", "message"])
    for row in rows:
        s, h = float(row["speed_rpm"]), float(row["helix_angle_deg"])
        point = sweep.sel(speed_rpm=s, helix_angle_deg=h)
        assert row["status"] == str(point["status"].values)
        if row["status"] == "ok":
            assert float(row["R"]) == float(point["dynamic_coefficient"])
            assert float(row["B2_rms_dynamic_N"]) == float(
                point["bearing_reaction_rms_dynamic"].sel(bearing="B2"))
            assert float(row["contact_loss_max"]) == float(point["contact_loss_max"])
            assert row["message"] == ""
        else:
            assert s == SPEEDS[3]
            assert row["R"] == "" and row["B1_rms_N"] == ""
            assert "did not converge" in row["message"]
    assert path.read_text().count("\n") == len(rows) + 1  # one line per row


def test_summary_csv_of_a_plain_sweep_and_of_a_run(run, tmp_path):
    plain = synthetic_sweep(SPEEDS[:4], steps_per_mesh=8)
    rows = _read_csv(write_summary_csv(plain, tmp_path / "plain.csv"))
    assert [float(r["speed_rpm"]) for r in rows] == SPEEDS[:4].tolist()
    assert "helix_angle_deg" not in rows[0]
    one = _read_csv(write_summary_csv(run, tmp_path / "run.csv"))
    assert len(one) == 1 and float(one[0]["speed_rpm"]) == run.attrs["speed_rpm"]
    assert float(one[0]["R"]) == float(run["dynamic_coefficient"])
    assert one[0]["status"] == "ok"
