"""Entry point of the ``mavpost`` command and the error boundary.

Library errors (:class:`mavpost.errors.MavpostError`) become one line on stderr and
their exit code; an operating-system error on a named file (disk full, permission
denied while writing) becomes one line and exit code 74; anything else is a bug and
says so.  ``--debug`` shows tracebacks.
"""

from __future__ import annotations

import sys
from typing import Any

import click

from mavpost import __version__
from mavpost.cli import commands
from mavpost.errors import MavpostError


class _Root(click.Group):
    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except MavpostError as err:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            click.echo(f"mavpost: error: {err}", err=True)
            ctx.exit(err.exit_code)
        except (KeyboardInterrupt, BrokenPipeError):
            ctx.exit(130)
        except (click.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except Exception as err:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            if isinstance(err, OSError) and err.filename:  # the file system said no
                click.echo(f"mavpost: error: {err.filename}: {err.strerror or err}; check "
                           "the path, its permissions and the free space", err=True)
                ctx.exit(74)
            click.echo(  # a bug: one line unless --debug
                f"mavpost: internal error: {type(err).__name__}: {err} "
                "(run again with --debug for the traceback, and please report it)",
                err=True,
            )
            ctx.exit(70)


@click.group(cls=_Root, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="mavpost")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Post-process small-UAV flight logs: GNSS/INS navigation, comparison against a
    reference, HTML reports and sense-and-avoid replay.

    Start with `mavpost demo`.
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


commands.register(cli)


def main() -> None:
    """Console-script entry point."""
    cli.main(prog_name="mavpost", standalone_mode=True)
    sys.exit(0)
