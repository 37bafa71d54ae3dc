"""A flight review: one offline HTML page (Bokeh) per tlog, with the decisions, their explanations and the telemetry.

`write_review(tlog, out_html, kml=None)` is the entry point (xdrone review, and a mission beside its tlog).
"""

from xdrone.review.build import write_review

__all__ = ["write_review"]
