"""``python -m bt_manip ...`` is ``bt ...``."""

from .cli.main import console_main

console_main()
