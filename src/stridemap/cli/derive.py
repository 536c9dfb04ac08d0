"""``stridemap derive TEMPLATE.py [--name NAME] --out DIR``: derive a template file (its
Lagrangian, contacts and events; :mod:`stridemap.derive`) into a generated module
``DIR/<name>.py`` and its equations ``DIR/equations/<name>.json``, which every command then
takes as MODEL. Needs the ``derive`` extra (sympy); an incomplete or inconsistent template
(:class:`~stridemap.derive.template.TemplateError`, naming the template line) is one line on
stderr and exit status 2. It never overwrites a file it did not write, a built-in's module, nor
takes a built-in's name (:mod:`stridemap.derive.output`) unless given ``--force``.

Example
-------
>>> from stridemap.cli.app import main
>>> main(["derive", "no_such_template.py", "--out", "gen"])     # one line on stderr: does not exist
2
"""
from __future__ import annotations

import argparse

from ..core.model import underivable
from .output import echo, echo_json
from .parsing import UsageError

__all__ = ["add_parser", "cmd_derive"]


def add_parser(sub, common):
    """Add ``derive`` to the subparsers ``sub`` (it takes no model: ``common`` is not used)."""
    pd = sub.add_parser("derive", help="derive a template file into a generated module (needs sympy)",
                        epilog="example:\n  stridemap derive my_slip.py --out gen\n  stridemap map gen/my_slip.py "
                               "--state 1,5 --touchdown-deg 25", formatter_class=argparse.RawDescriptionHelpFormatter)
    pd.add_argument("template", help="template file (defines template() returning a stridemap.derive.Template)")
    pd.add_argument("--name", help="name of the generated model (default: the template's)")
    pd.add_argument("--out", required=True, metavar="DIR", help="writes DIR/<name>.py and DIR/equations/<name>.json")
    pd.add_argument("--force", action="store_true",
                    help="write even over a file derive did not write (or wrote for another template), into the "
                         "built-in package, or under a built-in's name")
    pd.add_argument("--json", action="store_true", help="print the written paths as JSON")
    pd.set_defaults(func=cmd_derive, model=None)


def cmd_derive(args):
    """``stridemap derive TEMPLATE.py [--name NAME] --out DIR``: derive a template file."""
    try:
        from ..derive import DerivationError, TemplateError, build, load_template
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    try:
        tpl = load_template(args.template)
        py, js = build(tpl, args.out, name=args.name, log=(lambda *a: None) if args.json else print,
                       force=args.force)
    except TemplateError as exc:
        raise UsageError(str(exc)) from None
    except (DerivationError, ValueError) as exc:     # a derivation check, or sympy refusing the mechanics
        raise UsageError(underivable(args.template, exc)) from None
    except OSError as exc:     # a folder that cannot be created or written
        raise UsageError(f"cannot write the derived module into --out {args.out}: "
                         f"{exc.strerror or exc} ({exc.filename or args.out})") from None
    if args.json:
        echo_json("derive", {"name": tpl.name, "module": str(py), "equations": str(js)})
    else:
        echo(f"wrote {py} and {js}")
    return 0
