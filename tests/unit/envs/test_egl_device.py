"""EGL renders on the job's GPU (Slurm's or CUDA_VISIBLE_DEVICES'), and a GPU job that would
render on a software rasteriser is told, in one line, how to fix it."""

import pytest

from mp1bench.envs import render
from mp1bench.errors import UserError

GPU_VARS = ("SLURM_STEP_GPUS", "SLURM_JOB_GPUS", "CUDA_VISIBLE_DEVICES", "MUJOCO_EGL_DEVICE_ID")


@pytest.fixture
def env(monkeypatch):
    for key in GPU_VARS:  # set first, so that undo restores even what the code sets itself
        monkeypatch.setenv(key, "")
        monkeypatch.delenv(key)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    return monkeypatch


@pytest.mark.parametrize(
    "given, device",
    [
        ({"SLURM_STEP_GPUS": "3,5", "CUDA_VISIBLE_DEVICES": "0,1"}, "3"),
        ({"SLURM_JOB_GPUS": "6", "CUDA_VISIBLE_DEVICES": "0"}, "6"),
        ({"CUDA_VISIBLE_DEVICES": "2,3"}, "2"),
        ({"CUDA_VISIBLE_DEVICES": "2", "MUJOCO_EGL_DEVICE_ID": "1"}, "1"),  # the user's wins
        ({"CUDA_VISIBLE_DEVICES": "GPU-5d3c"}, None),  # a UUID: EGL's index is unknown
        ({}, None),
    ],
)
def test_the_egl_device_follows_the_jobs_gpu(env, given, device):
    for key, value in given.items():
        env.setenv(key, value)
    assert render.select_gl_backend() == "egl"
    assert render.os.environ.get("MUJOCO_EGL_DEVICE_ID") == device


def test_a_gpu_job_rendering_in_software_is_refused_in_one_line(env):
    render.check_renderer("llvmpipe (LLVM 15.0.7, 256 bits)")  # no GPU given: fine
    env.setenv("CUDA_VISIBLE_DEVICES", "1")
    render.check_renderer("NVIDIA A100-SXM4-80GB/PCIe/SSE2")
    with pytest.raises(UserError, match="has GPU 1: install the NVIDIA EGL library") as err:
        render.check_renderer("llvmpipe (LLVM 15.0.7, 256 bits)")
    assert "\n" not in str(err.value)
    env.setenv("MUJOCO_GL", "osmesa")  # rendering on the CPU, knowingly
    render.check_renderer("llvmpipe (LLVM 15.0.7, 256 bits)")
