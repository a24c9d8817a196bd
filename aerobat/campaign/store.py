"""A campaign's folder: its manifest, the prepared specs, and one result file per cell.

Layout of ``OUT``::

    campaign.json            manifest: format, maneuvers, conditions, seeds, first_seed,
                             spec digests
    prepared/<maneuver>.npz  the controller flown (:mod:`aerobat.campaign.spec`)
    cells/<cell id>.json     one finished flight each (:mod:`aerobat.campaign.cells`)
    summary.json, report.md, figures/*.png   written at the end

Every file is written atomically (:mod:`aerobat.io_utils`): a campaign killed at any
moment (even ``kill -9``) leaves only complete files, plus at most a hidden temporary
file that is ignored. ``--resume`` checks that the manifest is the same campaign, then
runs only the cells without a result file.
"""

from __future__ import annotations

import json
from pathlib import Path

from aerobat.io_utils import atomic_write_json

__all__ = ["MANIFEST_FORMAT", "CELL_FORMAT", "Store"]

MANIFEST_FORMAT = "aerobat.campaign/1"
CELL_FORMAT = "aerobat.campaign_cell/1"


class Store:
    """The files of the campaign in ``root`` (module docstring)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.cells_dir = self.root / "cells"
        self.prepared_dir = self.root / "prepared"

    @property
    def manifest_path(self) -> Path:
        return self.root / "campaign.json"

    def spec_path(self, maneuver: str) -> Path:
        return self.prepared_dir / f"{maneuver}.npz"

    def cell_path(self, cell_id: str) -> Path:
        p = self.cells_dir / f"{cell_id}.json"
        if p.parent != self.cells_dir:  # ids are slugs; this guards the invariant
            raise ValueError(f"cell id {cell_id!r} would leave {self.cells_dir}")
        return p

    def make_prepared_dir(self) -> None:
        """Create ``root/prepared`` (the specs are written before the manifest)."""
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"{self.root}: --out exists and is not a directory")
        self.prepared_dir.mkdir(parents=True, exist_ok=True)

    def open(self, manifest: dict, *, resume: bool) -> None:
        """Create the folders and the manifest, or (``resume``) check the existing one
        describes the same campaign. A one-line ValueError otherwise."""
        self.make_prepared_dir()
        if self.manifest_path.exists():
            if not resume:
                raise ValueError(f"{self.manifest_path}: a campaign is already there; "
                                 "--resume it or choose another --out")
            old = self.read_manifest()
            for k in ("maneuvers", "conditions", "seeds", "first_seed", "specs"):
                if old.get(k, 0 if k == "first_seed" else None) != manifest.get(k):
                    raise ValueError(f"{self.manifest_path}: field {k!r} differs from this "
                                     "campaign's; --resume needs the same maneuvers, "
                                     "conditions, seeds and prepared specs")
            return
        if resume and self.root.exists() and any(self.cells_dir.glob("*.json")):
            raise ValueError(f"{self.root}: cell results without a campaign.json")
        self.cells_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.manifest_path, {"format": MANIFEST_FORMAT, **manifest})

    def read_manifest(self) -> dict:
        try:
            d = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"{self.manifest_path}: unreadable manifest ({e})") from None
        if not isinstance(d, dict) or d.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"{self.manifest_path}: field 'format' is not "
                             f"{MANIFEST_FORMAT!r}")
        return d

    def done(self) -> set[str]:
        """Ids of the cells with a complete result file (temporary files are ignored)."""
        if not self.cells_dir.is_dir():
            return set()
        return {p.stem for p in self.cells_dir.glob("*.json") if not p.name.startswith(".")}

    def write_cell(self, result: dict) -> Path:
        """One cell's result, atomically."""
        return atomic_write_json(self.cell_path(result["cell"]),
                                 {"format": CELL_FORMAT, **result})

    def read_cells(self) -> list[dict]:
        """Every finished cell's result (sorted by id); a malformed file is a ValueError."""
        out = []
        for p in sorted(self.cells_dir.glob("*.json")):
            if p.name.startswith("."):
                continue
            try:
                d = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
                raise ValueError(f"{p}: unreadable cell result ({e})") from None
            if not isinstance(d, dict) or d.get("format") != CELL_FORMAT:
                raise ValueError(f"{p}: field 'format' is not {CELL_FORMAT!r}")
            if d.get("cell") != p.stem:
                raise ValueError(f"{p}: field 'cell' is {d.get('cell')!r}, not the file's name")
            out.append(d)
        return out
