"""Oracle labels and their dataset.

:mod:`~training.data.dataset` (the ``.npz`` format, validated reading, atomic writing, merging),
:mod:`~training.data.labels` (generation in Rust, in one process or on Ray) and
:mod:`~training.data.report` (figures of a dataset).
"""
