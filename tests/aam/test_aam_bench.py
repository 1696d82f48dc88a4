import json

from talkinghead.cli import main


def test_bench_aam_runs_and_reports_rates(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "aam", "--warp-frames", "10", "--model-frames", "30", "--n-texture", "10",
               "--frames", "20", "--methods", "em", "--no-peers", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "frames/s" in text and "(b) building an AAM from 20" in text
    res = json.loads(out.read_text())
    rates = res["warp_projection_fps"]["fps"]
    assert len(rates) >= 5 and all(v["best"] >= v["median"] > 0 for v in rates.values())
    assert 25000 < res["warp_projection_fps"]["pixels"] < 45000  # the 720x576 workload (the paper's frame size)
    em = res["build"]["talkinghead em (streaming EM-PCA)"]
    assert em["seconds"] > 0 and em["peak_traced_GB"] > 0 and em["texture_info"]["method"] == "em"
