"""A 'same'-padded stride-1 Conv1d that skips the taps which only ever see padding.

The U-Net runs at sequence lengths H, H/2, H/4 (horizon 4: lengths 4, 2 and 1). A kernel-5 conv
at length 1 reads its input only through its centre tap, at length 2 through three taps: the
other taps multiply zeros. `TapConv1d` computes those cases as one matmul over the live taps
(the same sums, without the zero terms, to rounding) and leaves every other case to the
convolution library. Its parameters are nn.Conv1d's, so state dicts are unchanged.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import torch.nn.functional as F
from torch import nn


def live_taps(length: int, kernel: int) -> slice | None:
    """The rule that picks the matmul path: return the taps (a slice of the kernel) of a
    'same'-padded (padding kernel // 2), stride-1 conv of odd `kernel` that touch data at
    sequence `length`, when some taps touch only padding (length <= kernel // 2); else None
    (every tap is live: the convolution library's kernel).

    Why not on the device or the size: where taps are cut, the matmul does fewer multiply-adds
    than any convolution kernel can (1 of 5 taps at length 1, 3 of 5 at length 2), and a GEMM
    of that shape is what cuDNN and oneDNN are fastest at, so it is no slower on a GPU at the
    paper's widths either (there the convolution also sees four zero taps of five at the
    U-Net's bottom). With every tap live, the im2col copy makes a matmul slower than oneDNN's
    convolution on a CPU (measured 1.1-1.5x at 64-128 channels, length 4), so it is not taken.
    """
    pad = kernel // 2
    if kernel % 2 == 0 or length > pad:
        return None
    return slice(pad - (length - 1), pad + length)


def conv1d_live_taps(x: torch.Tensor, w: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """Return conv1d(x, weight, bias, padding=kernel // 2) (B, C_out, L) for x (B, C_in, L) as
    one matmul, given `w = weight[:, :, live_taps(L, kernel)]` (C_out, C_in, 2 L - 1)."""
    b, c_in, length = x.shape
    if length == 1:  # only the centre tap: a plain linear layer
        return F.linear(x[..., 0], w[:, :, 0], bias)[..., None]
    k = w.shape[-1]
    pad = (k - 1) // 2
    cols = F.pad(x, (pad, pad)).unfold(2, k, 1)  # (B, C_in, L, k)
    cols = cols.permute(0, 2, 1, 3).reshape(b * length, c_in * k)
    w2 = w.reshape(w.shape[0], c_in * k).t()
    out = cols @ w2 if bias is None else torch.addmm(bias, cols, w2)
    return out.reshape(b, length, -1).transpose(1, 2)


class TapConv1d(nn.Conv1d):
    """nn.Conv1d ('same' padding, stride 1) that takes the live-taps matmul where live_taps
    says so; `conv(x, bias=False)` is the same map without its bias (a tangent's)."""

    def __init__(self, c_in: int, c_out: int, kernel: int) -> None:
        super().__init__(c_in, c_out, kernel, padding=kernel // 2)

    def conv(self, x: torch.Tensor, bias: bool = True) -> torch.Tensor:
        b = self.bias if bias else None
        taps = live_taps(x.shape[-1], self.kernel_size[0])
        if taps is None:
            return self._conv_forward(x, self.weight, b)
        return conv1d_live_taps(x, self._live_weight(taps), b)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)

    def _live_weight(self, taps: slice) -> torch.Tensor:
        """Return weight[:, :, taps]: a view, or inside `shared_live_weights` and without
        autograd a contiguous copy made once for the block."""
        w = self.weight
        if _SHARED is None or (torch.is_grad_enabled() and w.requires_grad):
            return w[:, :, taps]
        key = (id(self), taps.start, taps.stop)
        if key not in _SHARED:
            _SHARED[key] = w.detach()[:, :, taps].contiguous()
        return _SHARED[key]


_SHARED: dict[tuple[int, int, int], torch.Tensor] | None = None


@contextlib.contextmanager
def shared_live_weights() -> Iterator[None]:
    """Within the block, no-grad TapConv1d calls copy their live taps once and reuse them
    (for several passes over unchanged weights, e.g. MP1's reference pass and JVP). The
    weights must not change inside the block; the copies are dropped at its end."""
    global _SHARED
    outer = _SHARED
    _SHARED = {} if outer is None else outer
    try:
        yield
    finally:
        _SHARED = outer
