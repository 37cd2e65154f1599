"""The applications: the ``tgear`` command line, the notebook dashboard and the text
summaries they print.
"""
