"""Every file format other than DNA: glTF 2.0 and OBJ export, clip files (CSV/JSON), and the
readers of performances. May import :mod:`dnarig.anim` and everything below it.
"""

from dnarig.exchange.takes import read_take  # noqa: E402  (performance takes: dnarig.exchange.read_take)
