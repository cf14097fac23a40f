"""Offscreen rendering: the look (lights, shadows, camera), the overlay and
the video job that renders in a child process (:mod:`.worker`)."""
