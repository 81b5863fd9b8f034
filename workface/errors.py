"""Errors that mean the user gave bad input, as opposed to bugs in Workface, and how their messages name many things."""

from collections.abc import Sequence

#: How many names a message lists before "and N more".
LISTED_NAMES = 5


def listing(names: Sequence[str], most: int = LISTED_NAMES) -> str:
    """The first ``most`` of ``names`` joined, and how many more there are: ``"a, b, c and 4 more"``."""
    more = f" and {len(names) - most} more" if len(names) > most else ""
    return ", ".join(names[:most]) + more


class WorkfaceError(Exception):
    """A user-facing problem: the CLI prints its message on one line and exits with ``exit_code``."""

    exit_code = 2


class EvidenceInsufficient(WorkfaceError):
    """The inputs were read and a report written, but the cloud cannot support the detected state.

    Its own exit code tells a script that the report exists and why it is not to be trusted
    (report.json's ``confidence`` section), apart from input that could not be read at all.
    """

    exit_code = 3


def first_line(error: BaseException) -> str:
    """The first line of ``error``'s message, or its type's name when it has none.

    Parsers of other libraries (ifcopenshell, ifc4d, ifctester, libE57Format) raise messages of many
    lines of context; the first says what failed.
    """
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
