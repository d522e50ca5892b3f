"""`oih nets ...`, `oih bench drive` and `oih bench all` end to end (figures printed, never
asserted on speed)."""

import json
import os

import matplotlib.image as plt_image
import numpy as np

from sumo_nets import list_networks


def test_nets_list_build_show(oih, tmp_path):
    res = oih("nets", "list")
    assert res.returncode == 0
    assert [ln.split()[0] for ln in res.stdout.splitlines()] == list_networks()
    res = oih("nets", "build")
    assert res.returncode == 0
    paths = [ln.split(": ", 1)[1] for ln in res.stdout.splitlines()]
    assert len(paths) == len(list_networks()) and all(p.endswith(".net.xml") for p in paths)
    png = tmp_path / "net.png"
    res = oih("nets", "show", "roundabout", "--out", str(png))
    assert res.returncode == 0
    img = plt_image.imread(png)[..., :3]  # the roads are drawn in their grey
    assert np.all(np.abs(img - 0x8C / 255) < 0.02, axis=-1).mean() > 0.01
    res = oih("nets", "show", "motorway", "--out", str(png))
    assert res.returncode == 2 and "valid choices: bottleneck" in res.stderr


def test_bench_drive_json_reports_the_ratio(oih):
    res = oih("bench", "drive", "--agents", "4,8", "--decisions", "10", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert {"env_over_raw", "agent_steps_per_s", "rows", "peak_rss_mb"} <= set(out)
    assert [r["agents"] for r in out["rows"]] == [4, 8]
    for row in out["rows"]:
        # the env and the raw loop ran the same simulation (timings are not asserted on)
        assert row["env_vehicles"] == row["raw_vehicles"] >= row["agents"]
    bad = oih("bench", "drive", "--agents", "4,x")
    assert bad.returncode == 2 and "comma-separated" in bad.stderr


def test_bench_all_table_describes_the_machine():
    from cli.bench import machine, write_markdown

    about = machine()
    assert about["cores"] == str(os.cpu_count()) and "torch" in about["packages"]
    rows = [{"benchmark": "drive", "setting": "roundabout, 40 agents", "figure": "env / raw",
             "value": 1.6}]
    text = write_markdown(rows, about, quick=False)
    assert "| drive " in text and "- **cpu**:" in text and "quick" not in text


def test_bench_all_refuses_a_bad_out_before_running_anything(oih_inprocess, tmp_path):
    code, out, err = oih_inprocess("bench", "all", "--out", tmp_path / "bench.txt")
    assert code == 2 and out == "" and err.startswith("error: ") and ".md" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "bench.txt").exists()


def test_bench_train_nav_refuses_a_bad_env_count_before_running_anything(oih_inprocess):
    for args, why in ((["--envs", "32,0"], "must be a positive number"),
                      (["--envs", "32,x"], "comma-separated"),
                      (["--rooms", "garage"], "garage"),
                      (["--precision", "fp32,fp16"], "fp16"),
                      (["--precision", ","], "no precision")):
        code, out, err = oih_inprocess("bench", "train", "--world", "nav", *args)
        assert code == 2 and out == "" and err.startswith("error: ") and why in err, err
        assert len(err.strip().splitlines()) == 1
