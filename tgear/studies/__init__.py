"""The source paper's study: its figures and tables recomputed (``tgear paper``).
"""
