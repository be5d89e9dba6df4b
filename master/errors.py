"""One error type for everything a user can get wrong, formatted as one line naming file, component, variable and time."""
from __future__ import annotations


class HilsError(Exception):
    """A failure the user can act on; the CLI prints `message` and exits with code 2."""

    exit_code = 2

    def __init__(self, what: str, *, file: str | None = None, component: str | None = None,
                 variable: str | None = None, time: float | None = None, hint: str | None = None):
        self.what = what
        self.file = file
        self.component = component
        self.variable = variable
        self.time = time
        self.hint = hint
        super().__init__(self.message)

    @property
    def message(self) -> str:
        where = []
        if self.file:
            where.append(f"file {self.file}")
        if self.component:
            where.append(f"component {self.component}")
        if self.variable:
            where.append(f"variable {self.variable}")
        if self.time is not None:
            where.append(f"t={self.time:.9g} s")
        text = f"error: {self.what}"
        if where:
            text += " (" + ", ".join(where) + ")"
        if self.hint:
            text += f"; {self.hint}"
        return text

    def located(self, **kw) -> "HilsError":
        """The same error with missing location fields filled in."""
        for k, v in kw.items():
            if getattr(self, k) is None and v is not None:
                setattr(self, k, v)
        self.args = (self.message,)
        return self


def closest(name: str, candidates, n: int = 3) -> str:
    """A hint listing the closest names, for unknown-variable errors."""
    import difflib

    cands = list(candidates)
    best = difflib.get_close_matches(name, cands, n=n, cutoff=0.4)
    if not best:
        low = name.lower()
        best = [c for c in cands if low in c.lower()][:n]
    return ("closest: " + ", ".join(best)) if best else "no similar names"
