"""Reads the diff's HTML report back for tests: event rows, cards, per-run counts, image sources, and its
pictures: timeline lanes and markers, switch bars, counterfactual verdicts, the filter's inputs and labels."""

from __future__ import annotations

from html.parser import HTMLParser


class ReportParser(HTMLParser):
    """The report's machine-readable parts: event rows (each with its verdict cells' texts), fragmentation
    rows, cards, per-run counts, image sources; the timelines' lanes ((gt id, run index) -> its stretches
    (first, last, track)) and markers, the switch bars, each run's counterfactual counts and sentence;
    the ids of every element, the filter's inputs and what each label is for."""

    def __init__(self) -> None:
        super().__init__()
        self.events: list[dict[str, str]] = []
        self.verdict_texts: list[list[str]] = []
        self.fragments: list[dict[str, str]] = []
        self.cards: list[dict[str, str]] = []
        self.images: list[str] = []
        self.card_images: list[int] = []
        self.counts: dict[tuple[str, str], str] = {}
        self.lanes: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
        self.markers: list[dict[str, str]] = []
        self.bars: list[dict[str, str]] = []
        self.sentences: dict[str, str] = {}
        self.ids: set[str] = set()
        self.inputs: list[dict[str, str]] = []
        self.labels: list[str] = []
        self.links: list[str] = []
        self._count: tuple[str, str] | None = None
        self._lane: tuple[int, int] | None = None
        self._verdict = False
        self._sentence: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        if "id" in values:
            self.ids.add(values["id"])
        if "href" in values:
            self.links.append(values["href"])
        if tag == "tr" and "event" in values.get("class", ""):
            self.events.append(values)
            self.verdict_texts.append([])
        elif tag == "tr" and values.get("class") == "fragment":
            self.fragments.append(values)
        elif tag == "td" and "verdict" in values.get("class", "").split():
            self._verdict = True
        elif tag == "g" and values.get("class") == "lane":
            self._lane = (int(values["data-gt"]), int(values["data-run-index"]))
            self.lanes[self._lane] = []
        elif tag == "rect" and self._lane is not None and "data-track" in values:
            stretch = (int(values["data-first"]), int(values["data-last"]), int(values["data-track"]))
            self.lanes[self._lane].append(stretch)
        elif tag == "a" and "marker" in values.get("class", "").split():
            self.markers.append(values)
        elif tag == "rect" and "data-count" in values:
            self.bars.append(values)
        elif tag == "input":
            self.inputs.append(values)
        elif tag == "label":
            self.labels.append(values["for"])
        elif tag == "p" and "data-cf-sentence" in values:
            self._sentence = values["data-cf-sentence"]
        elif tag == "section" and values.get("class") == "card":
            self.cards.append(values)
            self.card_images.append(0)
        elif tag == "img":
            self.images.append(values["src"])
            if self.card_images:
                self.card_images[-1] += 1
        elif tag == "td":
            for kind in ("idsw", "only"):
                if f"data-{kind}-run" in values:
                    self._count = (kind, values[f"data-{kind}-run"])
            if "data-cause-run" in values:
                self._count = (f"cause:{values['data-cause']}", values["data-cause-run"])
            if "data-fragment-run" in values:
                self._count = (f"fragment:{values['data-cause']}", values["data-fragment-run"])
            if "data-cf-run" in values:
                self._count = (
                    f"verdict:{values['data-cue']}:{values['data-verdict']}",
                    values["data-cf-run"],
                )

    def handle_endtag(self, tag: str) -> None:
        if tag == "g":
            self._lane = None
        elif tag == "td":
            self._verdict = False

    def handle_data(self, data: str) -> None:
        if self._count is not None:
            self.counts[self._count] = data.strip()
            self._count = None
        if self._verdict:
            self.verdict_texts[-1].append(data.strip())
        if self._sentence is not None:
            self.sentences[self._sentence] = data
            self._sentence = None


def parse(text: str) -> ReportParser:
    parser = ReportParser()
    parser.feed(text)
    return parser


class IndexParser(HTMLParser):
    """A split's index report: its sequence rows (in order, with their links), totals and cause counts."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, str]] = []
        self.links: list[str] = []
        self.counts: dict[tuple[str, str], str] = {}
        self.unfinished = ""
        self._count: tuple[str, str] | None = None
        self._in_unfinished = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        if tag == "tr" and values.get("class") == "sequence":
            self.rows.append(values)
        elif tag == "a":
            self.links.append(values["href"])
            if self.rows and values.get("class") in ("report", "recording"):
                self.rows[-1][values["class"]] = values["href"]
        elif tag == "td" and "data-total-idsw" in values:
            self._count = ("idsw", values["data-total-idsw"])
        elif tag == "td" and "data-cause-run" in values:
            self._count = (f"cause:{values['data-cause']}", values["data-cause-run"])
        elif tag == "td" and "data-fragment-run" in values:
            self._count = (f"fragment:{values['data-cause']}", values["data-fragment-run"])
        elif tag == "p" and values.get("id") == "unfinished":
            self._in_unfinished = True

    def handle_endtag(self, tag: str) -> None:
        if tag == "p":
            self._in_unfinished = False

    def handle_data(self, data: str) -> None:
        if self._count is not None:
            self.counts[self._count] = data.strip()
            self._count = None
        if self._in_unfinished:
            self.unfinished += data


def parse_index(text: str) -> IndexParser:
    parser = IndexParser()
    parser.feed(text)
    return parser
