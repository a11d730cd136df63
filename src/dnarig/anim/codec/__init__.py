"""The animation curve codec behind ``.dnaclip``: float32 curves coded lossless (bit-exact) or
within an error bound, in independently decodable chunks of frames. :mod:`.curves` is the
codec, :mod:`.kernels` its numba loops; the file container is :mod:`dnarig.exchange.dnaclip`."""

from dnarig.anim.codec.curves import EncodedCurves, decode_curves, encode_curves

__all__ = ["EncodedCurves", "encode_curves", "decode_curves"]
