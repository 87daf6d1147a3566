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
