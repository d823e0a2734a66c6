"""`mavpost inspect`: what a log holds."""

from __future__ import annotations

import click

from mavpost.cli.common import Progress, progress_option, reader_options, reader_options_from
from mavpost.errors import MavpostError


class NothingReadableError(MavpostError):
    """None of the paths given holds a file mavpost could read."""

    exit_code = 2


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option("--recursive/--no-recursive", default=True, show_default=True,
              help="Search folders and their sub-folders (the default), or only the "
                   "files directly in a folder.")
@reader_options
@progress_option
def inspect(paths: tuple[str, ...], as_json: bool, recursive: bool, imu_mapping: str | None,
            imu_axes: str | None, imu_mount_rpy: str | None, topics: tuple[str, ...],
            progress: bool | None) -> None:
    """Summarise any readable log: channels, rates, durations, satellites, gaps.

    Each file is summarised on its own.  A folder stands for the files in it and, by
    default, in its sub-folders; files no reader claims are listed as skipped.  Files
    that cannot be read are listed with the reason, and the others are still
    summarised: the exit code is non-zero only when nothing could be read.
    """
    import json

    from mavpost.summary import (
        find_inputs,
        format_summary,
        nothing_read_reason,
        summarise_input,
    )

    opts = reader_options_from(imu_mapping, imu_axes, imu_mount_rpy, topics)
    found = find_inputs(paths, recursive=recursive, options=opts)
    summaries: list[dict] = []
    errors: list[MavpostError] = []
    failed: list[str] = []
    with Progress("inspect", len(found.files), progress) as bar:
        for p, fmt in found.files:
            with bar.step(p.name):
                s, err = summarise_input(p, fmt, opts)
            if s is not None:
                summaries.append(s)
                if not as_json:
                    click.echo(("\n" if len(summaries) > 1 else "")
                               + f"== {s['path']} ({s['format']}) ==")
                    click.echo(format_summary(s))
            elif err is not None:
                errors.append(err)
                failed.append(str(p))
    skipped = [str(p) for p in found.skipped]
    if as_json:
        unreadable = [{"path": p, "error": str(e)} for p, e in zip(failed, errors, strict=True)]
        click.echo(json.dumps({"files": summaries, "unreadable": unreadable,
                               "skipped": skipped}, indent=1, ensure_ascii=False,
                              allow_nan=False))
    if not summaries:
        if len(errors) == 1 and not skipped and not found.unsearched:
            raise errors[0]
        raise NothingReadableError(f"nothing could be read: {nothing_read_reason(found, errors)}")
    if as_json:
        return
    if errors:
        click.echo("\nunreadable:")
        for err in errors:
            click.echo(f"  {err}")
    if skipped:
        click.echo(f"\nskipped (no reader claims them): {', '.join(skipped)}")
