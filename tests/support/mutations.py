"""Byte mutations for fuzz tests of binary readers: a hypothesis strategy of edits and their use."""

from __future__ import annotations

from hypothesis import strategies as st


def edits(max_size: int) -> st.SearchStrategy:
    """Lists of 1 to ``max_size`` edits ``(op, position, byte)``: flip a bit, set a byte, cut the
    tail or insert a byte (positions are taken modulo the data's length + 1)."""
    return st.lists(st.tuples(st.sampled_from(["flip", "set", "cut", "insert"]), st.integers(0, 2**31),
                              st.integers(0, 255)), min_size=1, max_size=max_size)


def mutated(data: bytes, changes: list) -> bytes:
    """``data`` with ``changes`` (from :func:`edits`) applied one after another."""
    out = bytearray(data)
    for op, at, byte in changes:
        at %= len(out) + 1
        if op == "flip" and at < len(out):
            out[at] ^= 1 << (byte % 8)
        elif op == "set" and at < len(out):
            out[at] = byte
        elif op == "cut":
            del out[at:]
        elif op == "insert":
            out[at:at] = bytes([byte])
    return bytes(out)
