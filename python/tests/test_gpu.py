"""The GPU backend from Python (lavapipe in CI) computes the CPU's numbers bit for bit.

Without an adapter the test is skipped, unless PODSEARCH_REQUIRE_GPU=1 (CI), where it fails.
"""

import os

import numpy as np
import pytest

import podsearch
from conftest import PAPER, ROOM


def gpu_simulation(sc):
    try:
        return podsearch.Simulation(sc, backend="gpu")
    except RuntimeError as e:
        if os.environ.get("PODSEARCH_REQUIRE_GPU") == "1":
            pytest.fail(f"PODSEARCH_REQUIRE_GPU=1 but no GPU backend: {e}")
        pytest.skip(f"no GPU adapter: {e}")


@pytest.mark.parametrize("path", [PAPER, ROOM], ids=["paper", "room"])
def test_gpu_equals_cpu(path):
    sc = podsearch.Scenario.load(path)
    gpu = gpu_simulation(sc)
    cpu = podsearch.Simulation(sc, backend="cpu")
    assert gpu.backend == "gpu" and cpu.backend == "cpu"
    for _ in range(8):
        cpu.step()
        gpu.step()
        np.testing.assert_array_equal(cpu.labels, gpu.labels)
        np.testing.assert_array_equal(cpu.positions, gpu.positions)
        np.testing.assert_array_equal(cpu.pod.view(np.uint32), gpu.pod.view(np.uint32))
        assert cpu.mass == gpu.mass
    # plan/observe on the GPU too
    goals = gpu.plan()
    assert goals == cpu.plan()
    gpu.observe(gpu.drive())
    cpu.step()
    np.testing.assert_array_equal(cpu.pod.view(np.uint32), gpu.pod.view(np.uint32))
