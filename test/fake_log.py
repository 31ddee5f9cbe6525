"""A logger for the core loops' tests: it records (level, text) for each call of any level."""


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __getattr__(self, level):
        return lambda text: self.lines.append((level, text))

    def said(self, level: str, part: str) -> int:
        """How many lines at `level` contain `part`."""
        return sum(1 for lv, text in self.lines if lv == level and part in text)
