"""What the torch stages share: tensors from numpy without copies, functional scatters, and
the safe forms of ``sqrt``/``acos``/division whose gradients stay finite at their kinks."""

from __future__ import annotations

import warnings
from typing import Any, Optional

import numpy as np
import torch

__all__ = ["as_tensor", "index_buffer", "last_wins", "assign", "safe_sqrt", "safe_divide", "to_numpy",
           "SparseMatrix"]


def as_tensor(x: Any, dtype: Optional[torch.dtype] = None, device: Optional[torch.device] = None) -> torch.Tensor:
    """``x`` as a tensor without copying where that is possible: a tensor is returned as it
    is, a writable numpy array is wrapped (:func:`torch.from_numpy`, shared memory), anything
    else that speaks DLPack (CuPy, JAX, ... arrays, on their device) goes through
    :func:`torch.from_dlpack`, other array-likes are copied once. Then cast and moved (no-ops
    when ``dtype``/``device`` already match)."""
    if not isinstance(x, torch.Tensor):
        if isinstance(x, np.ndarray):
            x = torch.from_numpy(x if x.flags.writeable and x.dtype.isnative else np.array(x))
        elif hasattr(x, "__dlpack__"):
            x = torch.from_dlpack(x)
        else:
            x = torch.from_numpy(np.asarray(x, np.float64 if dtype == torch.float64 else np.float32))
    options = {k: v for k, v in (("dtype", dtype), ("device", device)) if v is not None}
    return x.to(**options) if options else x


def to_numpy(t: torch.Tensor) -> np.ndarray:
    """A detached tensor as numpy: a zero-copy view for CPU tensors (DLPack), one copy from a GPU."""
    t = t.detach()
    if t.device.type != "cpu":
        t = t.cpu()
    return np.from_dlpack(t.contiguous())


def index_buffer(a: Any) -> torch.Tensor:
    """Integer indices as an int64 tensor (module buffers: they follow ``.to(device)``, never a dtype)."""
    return torch.from_numpy(np.ascontiguousarray(np.asarray(a, np.int64)).copy())


def last_wins(index: np.ndarray) -> np.ndarray:
    """Positions of ``index`` to keep so that duplicates resolve as sequential assignment
    does (the last write wins), in their original order."""
    index = np.asarray(index, np.int64)
    if not len(index):
        return np.zeros(0, np.int64)
    _, last = np.unique(index[::-1], return_index=True)
    return np.sort(len(index) - 1 - last)


def assign(v: torch.Tensor, index: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """``v`` with ``v[..., index] = values`` (out of place; ``index`` distinct)."""
    if not index.numel():
        return v
    return v.index_copy(-1, index, values.to(v.dtype))


def safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    """``sqrt(x)`` with a zero gradient at ``x = 0`` (instead of infinity)."""
    positive = x > 0
    return torch.where(positive, torch.sqrt(torch.where(positive, x, torch.ones_like(x))), torch.zeros_like(x))


def safe_divide(a: torch.Tensor, b: torch.Tensor, where_zero: float = 0.0) -> torch.Tensor:
    """``a / b``, and ``where_zero`` (with a zero gradient) where ``b == 0``."""
    zero = b == 0
    return torch.where(zero, torch.full_like(a, where_zero), a / torch.where(zero, torch.ones_like(b), b))


class _SparseProduct(torch.autograd.Function):
    """``a @ x`` for a constant CSR matrix ``a``; the backward multiplies by its stored transpose
    (autograd's own rule for a sparse product transposes and coalesces ``a`` on every call)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, a: torch.Tensor, a_t: torch.Tensor) -> torch.Tensor:
        ctx.a_t = a_t
        return a @ x

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        return ctx.a_t @ grad, None, None


class SparseMatrix(torch.nn.Module):
    """A constant sparse ``(rows, cols)`` matrix (CSR, with its transpose for the backward);
    ``forward(x (..., cols, k)) -> (..., rows, k)``, differentiable in ``x``. Duplicate
    entries add up."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, values: np.ndarray, shape: tuple) -> None:
        super().__init__()
        index = torch.from_numpy(np.stack([np.asarray(rows, np.int64), np.asarray(cols, np.int64)]))
        coo = torch.sparse_coo_tensor(index, torch.from_numpy(np.asarray(values, np.float32).copy()), shape,
                                      check_invariants=True).coalesce()
        self.shape = tuple(shape)
        with warnings.catch_warnings():  # torch flags its CSR layout "beta" on first use
            warnings.filterwarnings("ignore", "Sparse CSR tensor support is in beta", UserWarning)
            self.register_buffer("matrix", coo.to_sparse_csr())
            self.register_buffer("transposed", coo.t().coalesce().to_sparse_csr())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead, k = x.shape[:-2], x.shape[-1]
        flat = x.reshape((-1,) + x.shape[-2:]).permute(1, 0, 2).reshape(self.shape[1], -1)  # (cols, N*k)
        out = _SparseProduct.apply(flat, self.matrix, self.transposed)
        return out.reshape(self.shape[0], -1, k).permute(1, 0, 2).reshape(lead + (self.shape[0], k))
