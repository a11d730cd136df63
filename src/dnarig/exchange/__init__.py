"""Every file format other than DNA: glTF 2.0 and OBJ export, clip files (CSV/JSON), and the
readers of performances. May import :mod:`dnarig.anim` and everything below it.
"""
