import os

import pytest
import warp as wp

wp.config.quiet = True
wp.init()

# WARPSPH_TEST_DEVICES=cuda:0 restricts the device-parametrised tests (a CUDA-only Warp build)
DEVICES = os.environ.get("WARPSPH_TEST_DEVICES", "").split(",") if os.environ.get("WARPSPH_TEST_DEVICES") else (
    ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else []))


@pytest.fixture(params=DEVICES)
def device(request):
    """Every test that takes ``device`` runs on the CPU and, when present, on CUDA."""
    return request.param


def pytest_collection_modifyitems(items):
    """The CUDA case of a device-parametrised test carries the ``cuda`` marker (``-m cuda`` selects the GPU
    tests, ``-m "not cuda"`` the CPU ones)."""
    for item in items:
        spec = getattr(item, "callspec", None)
        device = spec.params.get("device") if spec is not None else None
        if device in DEVICES and device.startswith("cuda"):  # not a test's own device names (a refused "cuda:7")
            item.add_marker(pytest.mark.cuda)
