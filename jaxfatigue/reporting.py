"""The ergonomist's report (Jinja2 and matplotlib, imported only when a report is made):
`import jaxfatigue.reporting`.

`build_report` computes what the report says, `render_html` makes one self-contained HTML
page of it, `write_report` writes that page atomically and `write_pdf` prints it with
headless Chromium. Potvin's acceptable-effort equation is here too.
"""

from ._report._content import Report as Report
from ._report._content import build_report as build_report
from ._report._render import render_html as render_html
from ._report._render import write_pdf as write_pdf
from ._report._render import write_report as write_report
from ._report._standards import potvin_mae as potvin_mae
from ._report._standards import potvin_max_duty_cycle as potvin_max_duty_cycle
