import pytest
import warp as wp

wp.config.quiet = True
wp.init()

import os

# WARPSPH_TEST_DEVICES=cuda:0 restricts the device-parametrised tests (a CUDA-only Warp build)
DEVICES = os.environ.get("WARPSPH_TEST_DEVICES", "").split(",") if os.environ.get("WARPSPH_TEST_DEVICES") else (
    ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else []))


@pytest.fixture(params=DEVICES)
def device(request):
    """Every test that takes ``device`` runs on the CPU and, when present, on CUDA."""
    return request.param
