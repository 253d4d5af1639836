"""``frog classify``: P(person), ML orientation and expert weights of window images."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from frogcli import console
from frogcli.commands.common import JsonOption, QuietOption, handle_errors
from frogcli.errors import DataError
from frogcli.io.images import images_in, read_image
from frogcli.models.experts import EXPERT_NAMES, OrientationExperts


def collect_images(inputs: list[Path]) -> list[Path]:
    """Image files named directly or found (sorted) in the given folders.

    Raises
    ------
    DataError
        A path does not exist, or nothing to classify.
    """
    files: list[Path] = []
    for item in inputs:
        if item.is_dir():
            files.extend(images_in(item))
        elif item.exists():
            files.append(item)
        else:
            raise DataError(f"{item} does not exist: give window images or folders of them")
    if not files:
        raise DataError(f"no images in {', '.join(map(str, inputs))}: give window images "
                        "(png, jpg, ...) or folders of them")
    return files


def register(app: typer.Typer) -> None:
    @app.command("classify")
    @handle_errors
    def classify(
        inputs: list[Path] = typer.Argument(..., help="Window images or folders of them."),
        experts: str = typer.Option("default", "--experts", help="Experts artefact, or "
                                    "'default' (the shipped model)."),
        pdf: bool = typer.Option(False, "--pdf", help="Add the 360-bin orientation pdf."),
        strict: bool = typer.Option(False, "--strict", help="Reject images that are neither "
                                    "1:2 windows nor 96x160 INRIA crops (otherwise they are "
                                    "padded to 1:2)."),
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """P(person), body orientation and the four expert weights of window images.

        Each window is 1:2 with the person ~3/4 of its height, any size; the orientation is
        the maximum of the 360-bin pdf, in degrees.

        Example: frog classify --experts default crops/ --json
        """
        console.set_quiet(quiet or json_out)
        model = OrientationExperts.load(experts)
        files = collect_images(inputs)
        images, names = [read_image(p) for p in files], [str(p) for p in files]
        windows = model.prepare(images, strict=strict, names=names)
        out = model.predict(windows, detail=model.detail_windows(images, strict, names))
        results = []
        for i, path in enumerate(files):
            item = {"file": str(path),
                    "person_probability": float(out.person_probability[i]),
                    "orientation_deg": float(out.orientation_deg[i]),
                    "weights": {n: float(w) for n, w in zip(EXPERT_NAMES, out.weights[i],
                                                              strict=True)}}
            if pdf:
                item["pdf"] = [float(v) for v in out.pdf[i]]
            results.append(item)
        if json_out:
            console.print_json({"experts": experts, "windows": results})
            return
        table = Table(title="frog classify", title_justify="left")
        for col in ("file", "P(person)", "orientation", *EXPERT_NAMES):
            table.add_column(col, justify="left" if col == "file" else "right",
                             overflow="fold")
        for item in results:
            table.add_row(item["file"], f"{item['person_probability']:.3f}",
                          f"{item['orientation_deg']:.0f}°",
                          *(f"{w:.2f}" for w in item["weights"].values()))
        console.out.print(table)
        if pdf:
            for item in results:
                console.out.print(f"{item['file']} pdf: "
                                  + " ".join(f"{v:.5f}" for v in item["pdf"]))
