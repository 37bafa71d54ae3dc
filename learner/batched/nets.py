"""Stacked MLPs for the batched trainer: parameters, forward, backward, Adam, torch views.

A stack holds the parameters of A Linear/ReLU MLPs in one (A, N) float32 array with per-layer
(A, in, out) views, so elementwise updates (Adam, clipping, target copies) are one numpy call
for all agents, and every matmul is one stacked `np.matmul` computing each agent's slice with
the same BLAS call whatever the other slices hold (which is why an agent's result does not
depend on its batch).
"""

from __future__ import annotations

import math

import numpy as np
import torch


class Stack:
    """The parameters of A MLPs as one (A, N) float32 array, with per-layer (A, in, out) views."""

    def __init__(self, n_agents: int, shapes: list[tuple[int, int]]) -> None:
        self.shapes = shapes
        sizes = [i * o + o for i, o in shapes]
        self.flat = np.zeros((n_agents, sum(sizes)), dtype=np.float32)
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        off = 0
        for i, o in shapes:
            w = self.flat[:, off:off + i * o].reshape(n_agents, i, o)
            off += i * o
            b = self.flat[:, off:off + o].reshape(n_agents, 1, o)
            off += o
            # Views, not copies: an in-place update of `flat` is an update of every layer.
            assert np.shares_memory(w, self.flat) and np.shares_memory(b, self.flat)
            self.layers.append((w, b))

    def forward(self, x: np.ndarray, keep: list | None = None) -> np.ndarray:
        """Outputs for (A, rows, in) inputs; `keep` collects each layer's input for `backward`."""
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            if keep is not None:
                keep.append(x)
            x = np.matmul(x, w)
            x += b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def load_linears(self, k: int, linears: list[torch.nn.Linear]) -> None:
        """Copy torch Linear layers (weight (out, in)) into slice k."""
        for (w, b), lin in zip(self.layers, linears):
            w[k] = lin.weight.detach().numpy().T
            b[k, 0] = lin.bias.detach().numpy()

    def alias_linears(self, k: int, linears: list[torch.nn.Linear]) -> None:
        """Make the Linear layers' parameters views of slice k (they then follow every update for free)."""
        for (w, b), lin in zip(self.layers, linears):
            lin.weight.data = torch.from_numpy(w[k].T)
            lin.bias.data = torch.from_numpy(b[k, 0])

    def store_linears(self, k: int, linears: list[torch.nn.Linear]) -> None:
        """Give the Linear layers contiguous copies of slice k (for saving: views would drag the whole stack along)."""
        for (w, b), lin in zip(self.layers, linears):
            lin.weight.data = torch.from_numpy(np.ascontiguousarray(w[k].T))
            lin.bias.data = torch.from_numpy(b[k, 0].copy())

    def slice_tensors(self, flat_row: np.ndarray) -> list[torch.Tensor]:
        """A row shaped like `flat` as torch tensors in Linear parameter order (weight (out, in), bias)."""
        one = Stack(1, self.shapes)
        one.flat[0] = flat_row
        out = []
        for w, b in one.layers:
            out += [torch.from_numpy(np.ascontiguousarray(w[0].T)), torch.from_numpy(b[0, 0].copy())]
        return out


def backward(params: Stack, inputs: list[np.ndarray], g: np.ndarray, grads: Stack) -> None:
    """Gradients of every layer into `grads`, from d(loss)/d(output) `g` and the kept layer inputs."""
    for i in range(len(params.layers) - 1, -1, -1):
        w = params.layers[i][0]
        gw, gb = grads.layers[i]
        gw[...] = np.matmul(inputs[i].transpose(0, 2, 1), g)
        np.sum(g, axis=1, keepdims=True, out=gb)
        if i > 0:
            g = np.matmul(g, w.transpose(0, 2, 1))
            g *= inputs[i] > 0  # ReLU: the layer's input is the previous ReLU's output


class Adam:
    """torch.optim.Adam's single-tensor step (no weight decay, no amsgrad) on a whole stack at once."""

    def __init__(self, like: np.ndarray, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.exp_avg = np.zeros_like(like)
        self.exp_avg_sq = np.zeros_like(like)
        self.beta1, self.beta2 = (float(b) for b in betas)
        self.eps = float(eps)
        self.steps = 0
        self._tmp = np.zeros_like(like)
        self._denom = np.zeros_like(like)

    def step(self, params: np.ndarray, grad: np.ndarray, lr: float) -> None:
        """One update of `params` in place; elementwise, so every agent's update is its own."""
        self.steps += 1
        t, b1, b2 = self.steps, self.beta1, self.beta2
        m, v = self.exp_avg, self.exp_avg_sq
        # torch's operations in torch's order, into preallocated buffers (the same roundings: each
        # elementwise IEEE operation is exact-rounded whatever array it writes to).
        tmp, denom = self._tmp, self._denom
        np.subtract(grad, m, out=tmp)                   # exp_avg.lerp_(grad, 1 - beta1)
        tmp *= np.float32(1 - b1)
        m += tmp
        v *= np.float32(b2)                             # exp_avg_sq.mul_(beta2).addcmul_(g, g, 1 - beta2)
        np.multiply(np.float32(1 - b2), grad, out=tmp)
        tmp *= grad
        v += tmp
        step_size = lr / (1 - b1 ** t)
        np.sqrt(v, out=denom)
        denom /= np.float32(math.sqrt(1 - b2 ** t))
        denom += np.float32(self.eps)
        np.divide(m, denom, out=tmp)                    # param.addcdiv_(m, denom, -step_size)
        tmp *= np.float32(step_size)
        params -= tmp


def clip_per_agent(grad: np.ndarray, max_norm: float) -> None:
    """clip_grad_norm_ per agent: scale each row of `grad` to a norm of at most `max_norm`, in place."""
    norm = np.sqrt((grad * grad).sum(axis=1))
    grad *= np.minimum(np.float32(max_norm) / (norm + np.float32(1e-6)), np.float32(1.0))[:, None]
