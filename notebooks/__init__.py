"""The project's notebooks, kept as percent-format Python scripts in ``notebooks/src``.

``python -m notebooks.build`` turns every ``src/NN-name.py`` into ``NN-name.ipynb`` and executes
it from a clean kernel (outputs stored); ``python -m notebooks.build --check`` verifies that the
committed notebooks are up to date with their sources. See :mod:`notebooks.build`.
"""
