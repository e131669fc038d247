"""Headless OpenGL selection (EGL, else OSMesa) and a MuJoCo depth-camera wrapper."""

from __future__ import annotations

import ctypes
import logging
import os
import sys
from typing import Any

import numpy as np

from mp1bench.errors import UserError

log = logging.getLogger(__name__)

_INSTALL_HINT = (
    "install the system package libegl1 (EGL, preferred) or libosmesa6 (OSMesa), "
    "e.g. `apt-get install libegl1`, or set MUJOCO_GL to a backend that works here"
)


def _loadable(*names: str) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def select_gl_backend() -> str:
    """Set MUJOCO_GL (when unset) to "egl" if libEGL loads, else "osmesa" if libOSMesa loads.

    Must run before `mujoco` is first imported, since MuJoCo reads MUJOCO_GL at import; when
    mujoco is already imported or MUJOCO_GL is set, nothing changes. Returns the backend name
    in effect ("" when none was found; rendering will then raise UserError).
    """
    # Mesa's software rasteriser (llvmpipe) renders a 128 x 128 depth image faster on one
    # thread than on several, and runs of a sweep each have one core; a user's setting wins
    os.environ.setdefault("LP_NUM_THREADS", "1")
    current = os.environ.get("MUJOCO_GL")
    if current:
        if current.lower() == "egl":
            follow_job_gpu()
        return current.lower()
    if "mujoco" in sys.modules:
        log.warning("mujoco was imported before MUJOCO_GL was chosen; rendering may fail")
        return ""
    if _loadable("libEGL.so.1", "libEGL.so"):
        backend = "egl"
    elif _loadable("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
        backend = "osmesa"
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    else:
        log.warning("neither libEGL nor libOSMesa could be loaded: %s", _INSTALL_HINT)
        return ""
    os.environ["MUJOCO_GL"] = backend
    if backend == "egl":
        follow_job_gpu()
    return backend


def job_gpu() -> str | None:
    """Return the index of the GPU this job was given: the first of SLURM_STEP_GPUS or
    SLURM_JOB_GPUS (the node's indices Slurm assigned), else the first of CUDA_VISIBLE_DEVICES
    when it is a number; None when no GPU is assigned (or only UUIDs name it)."""
    for key in ("SLURM_STEP_GPUS", "SLURM_JOB_GPUS", "CUDA_VISIBLE_DEVICES"):
        first = os.environ.get(key, "").split(",")[0].strip()
        if first.isdigit():
            return first
    return None


def follow_job_gpu() -> None:
    """Set MUJOCO_EGL_DEVICE_ID (unless set) to the job's GPU, so that EGL renders on it, not
    on another job's GPU or a software device (EGL lists the node's GPUs whatever
    CUDA_VISIBLE_DEVICES says)."""
    gpu = job_gpu()
    if gpu is not None:
        os.environ.setdefault("MUJOCO_EGL_DEVICE_ID", gpu)


_SOFTWARE = ("llvmpipe", "softpipe", "swrast", "software")


def check_renderer(renderer: str) -> None:
    """Raise UserError (one line, naming the fix) when a job with a GPU renders through EGL on
    a software rasteriser (`renderer`: the GL_RENDERER string): silently many times slower."""
    gpu = job_gpu()
    if gpu is None or os.environ.get("MUJOCO_GL", "").lower() != "egl":
        return
    if any(word in renderer.lower() for word in _SOFTWARE):
        raise UserError(
            f"EGL renders on the CPU ({renderer}) although this job has GPU {gpu}: install the "
            "NVIDIA EGL library on the node (libEGL_nvidia.so.0, package libnvidia-gl-<driver>)"
            ", or set MUJOCO_EGL_DEVICE_ID to the GPU's EGL index, or MUJOCO_GL=osmesa to "
            "render on the CPU knowingly"
        )


def gl_renderer(renderer: Any) -> str:
    """Return the GL_RENDERER string of a mujoco.Renderer's context ("" if unreadable)."""
    try:
        renderer._gl_context.make_current()
        from OpenGL import GL

        return GL.glGetString(GL.GL_RENDERER).decode()
    except Exception:  # no context, no PyOpenGL: nothing to judge by
        return ""


def import_mujoco() -> Any:
    """Choose the GL backend, import and return `mujoco`.

    Raises UserError naming the system package to install when MuJoCo's GL backend fails to
    load (e.g. MUJOCO_GL=osmesa without libosmesa6).
    """
    select_gl_backend()
    try:
        import mujoco
    except Exception as exc:
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise UserError(
            f"importing mujoco failed with MUJOCO_GL={backend} ({type(exc).__name__}: {exc}); "
            f"{_INSTALL_HINT}"
        ) from exc
    return mujoco


_HIDDEN_GROUP = 5  # a geom group the default scene options do not draw


def geoms_outside(model: Any, data: Any, cam_id: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Return the ids of the geoms that cannot change which points of the camera's depth image
    fall inside the box [lo, hi], nor where: those whose world bounding box lies wholly
    beyond one face plane of the box while the camera is on the box's side of that plane.

    Why: along a ray from the camera the distance past a plane grows linearly, so once a ray
    has crossed to the far side of the plane at such a geom, every surface behind the geom
    (and the far plane) is on the far side too, outside the box. Leaving the geom out changes
    only the pixels where it was in front, and those pixels' points stay outside the box.
    Horizontal planes (a floor) count by their height; other planes are always kept."""
    mujoco = import_mujoco()
    rot = data.geom_xmat.reshape(-1, 3, 3)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", rot, model.geom_aabb[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), model.geom_aabb[:, 3:])
    plane = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    flat = plane & (np.abs(rot[:, 2, 2]) == 1.0)  # a horizontal plane: only its height counts
    centre[flat], half[flat] = data.geom_xpos[flat], (np.inf, np.inf, 0.0)
    cam = data.cam_xpos[cam_id]
    beyond = ((centre + half < lo) & (cam >= lo)) | ((centre - half > hi) & (cam <= hi))
    return np.flatnonzero(beyond.any(axis=1) & (~plane | flat))


class DepthCamera:
    """Render metric depth from one named camera of a MuJoCo model and expose its pose."""

    def __init__(
        self, model: Any, camera: str, height: int = 128, width: int = 128, samples: int = 0
    ) -> None:
        """Create an offscreen depth renderer for `camera` with `samples` multisamples (the
        model's default is 4; depth is read from the resolved buffer, where multisampling
        changes nothing measured but costs a fifth of the render).

        Raises UserError naming the system package to install when no headless OpenGL
        context can be created, and for an unknown camera name.
        """
        mujoco = import_mujoco()
        self.model = model
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise UserError(f"camera {camera!r} not in the model; cameras: {', '.join(names)}")
        self.camera = camera
        self.cam_id = int(cam_id)
        self.fovy = float(model.cam_fovy[cam_id])
        before = int(model.vis.quality.offsamples)
        model.vis.quality.offsamples = int(samples)  # read when the offscreen buffer is made
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:
            backend = os.environ.get("MUJOCO_GL")
            why = (
                f"with MUJOCO_GL={backend}"
                if backend
                else "(MUJOCO_GL was unset when mujoco was imported; set MUJOCO_GL=egl)"
            )
            raise UserError(
                f"headless rendering failed {why} ({type(exc).__name__}: {exc}); {_INSTALL_HINT}"
            ) from exc
        finally:
            model.vis.quality.offsamples = before
        if job_gpu() is not None:
            check_renderer(gl_renderer(self._renderer))
        self._renderer.enable_depth_rendering()

    def render(self, data: Any, box: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Return the (H, W) float32 metric depth image of the current state of `data`.

        With `box` (lo, hi), the geoms `geoms_outside` finds are left out of the render: the
        image then differs only at pixels whose points lie outside the box, so the points
        inside it are the same, bit for bit, and the render is cheaper."""
        hidden = geoms_outside(self.model, data, self.cam_id, *box) if box is not None else []
        groups = self.model.geom_group[hidden].copy()
        self.model.geom_group[hidden] = _HIDDEN_GROUP
        try:
            self._renderer.update_scene(data, camera=self.cam_id)
        finally:
            self.model.geom_group[hidden] = groups
        return np.asarray(self._renderer.render(), dtype=np.float32)

    def rgb(self, data: Any) -> np.ndarray:
        """Return the (H, W, 3) uint8 colour image of the current state of `data`, from a
        colour renderer opened on first use (nothing colour is rendered unless asked); a
        camera whose up axis points down (Meta-World v3's corner2 is rolled 180 degrees) is
        turned upright."""
        import mujoco

        if getattr(self, "_colour", None) is None:
            self._colour = mujoco.Renderer(self.model, self._renderer.height, self._renderer.width)
        self._colour.update_scene(data, camera=self.cam_id)
        image = np.asarray(self._colour.render(), dtype=np.uint8)
        up = data.cam_xmat[self.cam_id].reshape(3, 3)[:, 1]
        return (image[::-1, ::-1] if up[2] < 0 else image).copy()

    def segment(self, data: Any) -> np.ndarray:
        """Return the (H, W) int32 id of the geom seen at each pixel of the current state of
        `data` (-1 where no geom is), from a segmentation renderer opened on first use."""
        import mujoco

        if getattr(self, "_segmenter", None) is None:
            height, width = self._renderer.height, self._renderer.width
            self._segmenter = mujoco.Renderer(self.model, height, width)
            self._segmenter.enable_segmentation_rendering()
        self._segmenter.update_scene(data, camera=self.cam_id)
        seg = np.asarray(self._segmenter.render())  # (H, W, 2): object id, object type
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        return np.where(is_geom, seg[..., 0], -1).astype(np.int32)

    def pose(self, data: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return the camera's world position (3,) and rotation matrix (3, 3) in `data`."""
        return data.cam_xpos[self.cam_id].copy(), data.cam_xmat[self.cam_id].reshape(3, 3).copy()

    def close(self) -> None:
        """Free the GL context (safe to call twice)."""
        for name in ("_renderer", "_segmenter", "_colour"):
            renderer = getattr(self, name, None)
            if renderer is not None:
                renderer.close()
                setattr(self, name, None)
