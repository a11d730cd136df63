"""The evaluation stages of a compiled rig, one module per stage (``riglogic-eval.md`` 4).

Each stage is built once from a DNA (immutable afterwards) and evaluates a batch of frames in
place on a :class:`~dnarig.rig.stages.base.Frame`: the control vector ``[raw | psd | ml | rbf]``
and the output buffers.
"""
