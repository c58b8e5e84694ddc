"""The end-to-end safety flights and fuzzing; their hypothesis profile lives in
``tests/conftest.py`` (the control folder's property tests share it)."""
