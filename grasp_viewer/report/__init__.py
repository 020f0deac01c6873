"""A diff shown to people: the HTML failure report (diff_report, with its crops and the shared HTML pieces)
and the terminal tables (console)."""
