"""Reports: a small document model (:mod:`avc.report.document`, Markdown and self-contained HTML)
and the content of the ``avc run`` report (:mod:`avc.report.run`)."""

from avc.report.document import Report

__all__ = ["Report"]
