"""The validation suite: RBF, convex and toppra side by side (``python -m validation``)."""
