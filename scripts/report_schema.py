"""The report check of the scripts (findings.py, plot_report.py): scripts/pgvar_tools/report_schema.py."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pgvar_tools.report_schema import SCHEMA_PATH, SchemaError, load_report, validate  # noqa: E402,F401
