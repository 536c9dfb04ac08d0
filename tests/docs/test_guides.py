"""The ``pycon`` examples of the guide pages run and print what the page shows (doctest).

Only self-contained pages are listed: ``templates.md``'s example needs the template file the page
walks through, which its own walk-through test derives."""
import doctest
import re
from pathlib import Path

import numpy as np
import pytest

DOCS = Path(__file__).parents[2] / "docs"
SELF_CONTAINED = ("robot-guide.md",)


def pycon_blocks(text: str) -> list[str]:
    """The bodies of the ```pycon fenced blocks of a Markdown page."""
    return re.findall(r"```pycon\n(.*?)```", text, flags=re.S)


@pytest.mark.parametrize("page", SELF_CONTAINED)
def test_the_pages_python_examples_print_what_they_show(page):
    blocks = pycon_blocks((DOCS / page).read_text())
    assert blocks, f"{page} has no pycon example"
    parser, runner = doctest.DocTestParser(), doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for k, block in enumerate(blocks):
        test = parser.get_doctest(block, {"np": np}, f"{page}[{k}]", page, 0)
        result = runner.run(test)
        assert result.failed == 0, f"{page}: example {k} prints something else (see the output above)"
