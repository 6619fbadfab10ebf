"""smarod.track / smarod.weigh give the CLI's numbers; smarod.study runs a study on a Dask
LocalCluster and gets the same table as serially."""

import json
import subprocess

import pytest

import smarod
from test_cli import cli_path

pd = pytest.importorskip("pandas")
distributed = pytest.importorskip("distributed")
from smarod import study  # noqa: E402

# A short run: the circle fast, no calibration (about a second each).
FAST = {"max_speed_mm_s": 6.0, "calibrate": False}


def test_track_matches_the_cli_json():
    args = ["track", "--trajectory", "circle", "--max-speed-mm-s", "6", "--calibrate", "off",
            "--seed", "3", "--load-g", "10", "--no-log", "--json"]
    want = json.loads(subprocess.run([cli_path(), *args], capture_output=True, check=True, text=True).stdout)
    got = smarod.track("circle", seed=3, load_g=10.0, **FAST).to_dict()
    for key, value in want.items():
        assert got[key] == value, key


def test_track_with_a_load_profile_matches_the_cli_json_and_names_the_points_out_of_reach():
    # 200 g on the square from 5 s into the drawing, the controller told the plant's load: the
    # corners are beyond the springs (#23, docs/load-and-identify.md).
    args = ["track", "--trajectory", "square", "--max-speed-mm-s", "4", "--calibrate", "off",
            "--load-profile", "0:0,5:0,5:200", "--told-load-profile", "--no-log", "--json"]
    want = json.loads(subprocess.run([cli_path(), *args], capture_output=True, check=True, text=True).stdout)
    got = smarod.track("square", max_speed_mm_s=4.0, calibrate=False, load_profile="0:0,5:0,5:200",
                       told_load_profile=True).to_dict()
    assert got.pop("seed") == 0
    assert got == want
    assert got["load_belief"] == "told" and got["unreachable"]
    assert all(s["load_g"] == 200.0 and s["shortfall_mm"] > 0 for s in got["unreachable"])
    with pytest.raises(ValueError, match="choose one"):
        smarod.track("square", load_profile="0:0", online_load=True, told_load_profile=True)


def test_weigh_matches_the_cli_json():
    args = ["weigh", "--load-g", "15", "--settle-s", "20", "--record-s", "2", "--seed", "2", "--json"]
    want = json.loads(subprocess.run([cli_path(), *args], capture_output=True, check=True, text=True).stdout)
    got = smarod.weigh(15.0, seed=2, settle_s=20.0, record_s=2.0).to_dict()
    assert got == want


def test_plant_overrides_change_the_run_and_an_unknown_key_is_refused():
    base = smarod.track("circle", **FAST)
    warm = smarod.track("circle", plant_config={"thermal.ambient_c": 30}, **FAST)
    assert warm.max_error_pct != base.max_error_pct
    with pytest.raises(ValueError, match="thermal.ambient_cc"):
        smarod.track("circle", plant_config={"thermal.ambient_cc": 30}, **FAST)


SPEC = study.Study(
    trajectory="circle",
    seeds=[0, 1],
    samples=3,
    vary={"thermal.ambient_c": {"uniform": [18.0, 28.0]}, "load_g": [0.0, 600.0]},
    options=FAST,
)


def test_a_study_on_a_local_cluster_is_the_serial_table(tmp_path):
    runs = SPEC.runs()
    assert len(runs) == 12  # 2 loads x 3 plants x 2 seeds; load 600 g fails (out of range)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    with distributed.Client(cluster) as client:
        dask_df = study.run(SPEC, client=client, progress=False)
    cluster.close()
    serial = study.run(SPEC, workers=1, progress=False)
    cols = ["run_id", "seed", "thermal.ambient_c", "load_g", "status", "error",
            "max_error_pct", "mean_error_pct", "max_error_est_pct", "mean_error_est_pct", "wall_s"]
    assert list(dask_df.columns) == cols
    assert sorted(dask_df["run_id"]) == list(range(12)), "no lost run"
    failed = dask_df[dask_df["status"] == "error"]
    assert len(failed) == 6 and failed["error"].str.contains("load_g 600").all()
    assert (dask_df.loc[dask_df["status"] != "error", "status"] == "completed").all()
    pd.testing.assert_frame_equal(dask_df.drop(columns="wall_s"), serial.drop(columns="wall_s"))


def test_a_study_resumes_from_its_parquet_without_redoing_runs(tmp_path):
    out = str(tmp_path / "r.parquet")
    small = study.Study(trajectory="circle", seeds=[0], vary={"load_g": [0.0, 5.0]}, options=FAST)
    first = study.run(small, workers=1, out=out, progress=False)
    again = study.run(small, workers=1, out=out, progress=False)
    # Nothing re-ran: the wall times are the saved ones.
    assert list(again["wall_s"]) == list(first["wall_s"])
    bigger = study.Study(trajectory="circle", seeds=[0], vary={"load_g": [0.0, 5.0, 10.0]}, options=FAST)
    grown = study.run(bigger, workers=1, out=out, progress=False)
    assert list(grown["wall_s"][:2]) == list(first["wall_s"]) and len(grown) == 3


def test_a_toml_spec_runs_from_the_command_line(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[study]\ntrajectory = "circle"\nseeds = [0]\nsamples = 2\n'
        "[options]\nmax_speed_mm_s = 6.0\ncalibrate = false\n"
        "[vary]\nthermal.ambient_c = { normal = [22, 2] }\n"
    )
    out = tmp_path / "r.parquet"
    import sys
    subprocess.run([sys.executable, "-m", "smarod.study", str(spec), "--out", str(out),
                    "--workers", "1", "--no-progress"], check=True)
    df = pd.read_parquet(out)
    assert len(df) == 2 and "thermal.ambient_c" in df.columns
    assert (df["status"] == "completed").all()
