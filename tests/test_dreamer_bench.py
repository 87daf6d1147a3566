"""dreamer.bench refuses a CUDA run without a GPU, naming the reason."""

import pytest
import torch

from dreamer.bench import main


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_bench_refuses_cuda_without_a_gpu(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--device", "cuda", "--agents", "lidar", "--presets", "paper"])
    assert exit_info.value.code == 2
    assert "--device cuda: torch.cuda.is_available() is False" in capsys.readouterr().err


def test_bench_runs_rounds_round_major_and_reports_their_median_and_spread(
    tmp_path, monkeypatch, capsys
):
    import json

    import dreamer.bench as bench
    from racesim.cpu import HOW_TO_READ, cpu_info

    calls = []

    def fake_worker(agent, preset, updates, *args, **kw):  # no subprocess: the rounds' logic
        calls.append(agent)
        rate = {"lidar": [5.0, 2.0, 4.0], "multimodal": [3.0, 1.0, 2.5]}[agent][
            sum(a == agent for a in calls) - 1
        ]
        return {"agent": agent, "preset": preset, "device": "cpu", "precision": "fp32",
                "channels_last": True, "threads": 1, "omp_wait_policy": "PASSIVE",
                "params": 10, "batch": "16x32", "overlap": True, "num_envs": 4,
                **{k: 1.0 / rate for k in bench.MEDIANS}, "updates_per_s": rate}  # fmt: skip

    monkeypatch.setattr(bench, "_run_subprocess", fake_worker)
    out_json = tmp_path / "bench.json"
    argv = ["--agents", "lidar", "multimodal", "--rounds", "3", "--json", str(out_json)]
    main(argv)
    assert calls == ["lidar", "multimodal"] * 3  # round-major: each seen at three moments
    lines = capsys.readouterr().out.splitlines()
    assert f"cpu: {cpu_info().describe()}" in lines and HOW_TO_READ in lines
    table = {ln.split()[0]: ln.split() for ln in lines if ln.startswith(("lidar", "multimodal"))}
    assert table["lidar"][8:10] == ["4.00", "2.00-5.00"]  # median of 5, 2, 4 and its range
    assert table["multimodal"][8:10] == ["2.50", "1.00-3.00"]
    saved = json.loads(out_json.read_text())
    assert saved["rounds"] == 3 and saved["cpu"] == cpu_info().as_dict()
    lidar = saved["rows"][0]
    assert lidar["updates_per_s"] == 4.0 and lidar["updates_per_s_rounds"] == [5.0, 2.0, 4.0]
    assert (lidar["updates_per_s_min"], lidar["updates_per_s_max"]) == (2.0, 5.0)
