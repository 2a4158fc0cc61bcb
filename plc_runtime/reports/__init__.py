"""Reports: scenario runs on the virtual clock (``scenario``) and the paper's experiments
(``paper``), as CSV, plots and Markdown.

Rule: reports use the project, the scan core and the simulated plant; nothing below imports
them.
"""
