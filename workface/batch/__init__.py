"""``workface batch``: many captures a night on Dask distributed, one task graph a capture.

- :mod:`~workface.batch.manifest`: the manifest CSV, one row a capture.
- :mod:`~workface.batch.input_hashes`: what a capture's result depends on, as one content hash.
- :mod:`~workface.batch.stages`: the three stages of ``workface run`` as functions a worker runs.
- :mod:`~workface.batch.capture_graph`: one capture's stages submitted as Dask tasks, and its outcome.
- :mod:`~workface.batch.cluster`: a LocalCluster, or the cluster behind a scheduler address.
- :mod:`~workface.batch.runner`: the whole batch, reuse of unchanged captures, progress, Ctrl-C.
- :mod:`~workface.batch.summary` and :mod:`~workface.batch.summary_page`: ``summary.csv``/``.json`` and ``.html``.
"""
