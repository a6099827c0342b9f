"""The HTML report of a validation run: a builder, figures, jinja2 templates (package data)."""

from crossval.report.builder import build_html, write_outputs

__all__ = ["build_html", "write_outputs"]
