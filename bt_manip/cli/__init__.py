"""Command line: ``bt run|validate|show|skills|schema`` and ``bt-run``."""
