"""`mavpost inspect`: what a log holds."""

from __future__ import annotations

import click

from mavpost.cli.common import reader_options, reader_options_from


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@reader_options
def inspect(paths: tuple[str, ...], as_json: bool, imu_mapping: str | None,
            imu_axes: str | None, imu_mount_rpy: str | None, topics: tuple[str, ...]) -> None:
    """Summarise any readable log: channels, rates, durations, satellites, gaps.

    Each file is summarised on its own (a folder stands for the files in it).
    """
    import json

    from mavpost.formats.registry import expand_paths
    from mavpost.summary import format_summary, summarise_file

    opts = reader_options_from(imu_mapping, imu_axes, imu_mount_rpy, topics)
    found = expand_paths(paths, opts)
    skipped = [str(p) for p in found.skipped]
    if as_json:
        files = [summarise_file(p, fmt, opts) for p, fmt in found.files]
        click.echo(json.dumps({"files": files, "skipped": skipped}, indent=1,
                              ensure_ascii=False, allow_nan=False))
        return
    for i, (p, fmt) in enumerate(found.files):
        s = summarise_file(p, fmt, opts)
        click.echo(("\n" if i else "") + f"== {s['path']} ({s['format']}) ==")
        click.echo(format_summary(s))
    if skipped:
        click.echo(f"\nskipped (no reader claims them): {', '.join(skipped)}")
