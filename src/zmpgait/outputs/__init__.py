"""Stage 9, outputs: the HTML/Markdown report and ``zmpgait paper`` (every
experiment, then the report), videos (offscreen rendering), the interactive
viewer and the exported model folder.

May import: every stage below. Nothing below imports it.
"""
