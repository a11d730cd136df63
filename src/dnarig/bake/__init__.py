"""Baking at scale on Dask distributed: many takes onto many DNAs, at several LODs, into one
Zarr v3 store, resumable chunk by chunk and tolerant of lost workers. An app package: it may
import :mod:`dnarig.exchange`, :mod:`dnarig.anim`, :mod:`dnarig.mesh`, :mod:`dnarig.rig` and
:mod:`dnarig.dna`. Entry point: :func:`dnarig.bake.run.bake_store` (``dnarig bake ... --out``).
"""
