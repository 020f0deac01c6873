"""A diff shown to people: the HTML failure report (diff_report, with its crops, its pictures as inline SVG
(timelines), the counterfactual verdicts, the CSS-only filter of its rows and the shared HTML pieces)
and the terminal tables (console)."""
