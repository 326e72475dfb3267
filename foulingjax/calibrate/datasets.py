"""Experimental data sets with provenance (``calibration/data/*.csv``).

File format: a block of ``#`` header lines stating the publication, the conditions and
how the numbers were obtained, then one CSV header row and data rows. The loader
refuses a file whose header does not state where the numbers come from, or whose rows
are malformed, naming the file and line.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Dataset", "DatasetError", "load_dataset"]

#: words one of which the provenance header must contain (case-insensitive)
PROVENANCE_WORDS = ("publication", "source", "doi", "digitiz", "where the numbers", "tabulated")


class DatasetError(ValueError):
    """Raised for a file without provenance or with malformed rows."""


@dataclass
class Dataset:
    """A data set read by :func:`load_dataset`.

    Attributes:
        path: the file it was read from.
        provenance: the ``#`` header lines (publication, conditions, how the numbers were obtained).
        columns: column name -> array (float for numeric columns, str otherwise); with an
            uncertainty, also ``sigma``.
        uncertainty_note: how the uncertainty was obtained (stated by the source, or assumed by the caller).
        extra: free-form metadata.
    """

    path: str
    provenance: list[str]
    columns: dict[str, np.ndarray]
    #: how the uncertainty was obtained (stated by the source, or assumed by the caller)
    uncertainty_note: str = ""
    extra: dict = field(default_factory=dict)

    def __len__(self):
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def select(self, **equal):
        """Rows whose columns equal the given values, as a new Dataset."""
        mask = np.ones(len(self), bool)
        for k, v in equal.items():
            if k not in self.columns:
                raise DatasetError(f"{self.path}: no column {k!r}; columns are {', '.join(self.columns)}")
            mask &= self.columns[k] == v
        return Dataset(self.path, self.provenance, {k: c[mask] for k, c in self.columns.items()},
                       self.uncertainty_note, dict(self.extra))


def _parse(value):
    try:
        return float(value)
    except ValueError:
        return value


def load_dataset(path, numeric=None, sigma_column=None, assumed_sigma=None, assumed_note=None,
                 allow_missing=False):
    """Read a provenance-headed CSV.

    numeric: columns that must parse as numbers (default: every column whose first row
    does); a non-number there raises, naming the line. sigma_column: a column with
    one-standard-deviation uncertainties, if the source gives them; otherwise pass
    ``assumed_sigma`` (a number or an array) and ``assumed_note`` saying why.
    ``allow_missing``: empty numeric fields become NaN (gaps the source states).
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise DatasetError(f"{path}: cannot read ({e.strerror})") from None
    header = []
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        header.append(lines[i].lstrip("#").strip())
        i += 1
    text = " ".join(header).lower()
    if not header or not any(w in text for w in PROVENANCE_WORDS):
        raise DatasetError(f"{path}: no provenance header: the file must start with '#' lines stating the "
                           "publication/source of the numbers and how they were obtained")
    body = [ln for ln in lines[i:]]
    rows = list(csv.reader(body))
    if not rows:
        raise DatasetError(f"{path}: no column header after the provenance block (line {i + 1})")
    names = [c.strip() for c in rows[0]]
    if len(set(names)) != len(names) or any(not n for n in names):
        raise DatasetError(f"{path}: line {i + 1}: column names must be unique and non-empty; got {names}")
    data = []
    for j, r in enumerate(rows[1:]):
        lineno = i + 2 + j
        if not r or all(not c.strip() for c in r):
            continue
        if len(r) != len(names):
            raise DatasetError(f"{path}: line {lineno}: expected {len(names)} columns "
                               f"({', '.join(names)}), got {len(r)}")
        data.append((lineno, [c.strip() for c in r]))
    if not data:
        raise DatasetError(f"{path}: no data rows")
    if numeric is None:
        numeric = [n for k, n in enumerate(names) if isinstance(_parse(data[0][1][k]), float)]
    cols = {}
    for k, n in enumerate(names):
        if n in numeric:
            vals = []
            for lineno, r in data:
                if allow_missing and r[k] == "":
                    vals.append(np.nan)  # a gap the source states; never filled in
                    continue
                v = _parse(r[k])
                if not isinstance(v, float) or not np.isfinite(v):
                    raise DatasetError(f"{path}: line {lineno}: column {n!r} must be a finite number; got {r[k]!r}")
                vals.append(v)
            cols[n] = np.asarray(vals)
        else:
            cols[n] = np.asarray([r[k] for _, r in data])
    ds = Dataset(str(path), header, cols)
    if sigma_column is not None:
        if sigma_column not in cols:
            raise DatasetError(f"{path}: no uncertainty column {sigma_column!r}")
        ds.columns["sigma"] = cols[sigma_column]
        ds.uncertainty_note = f"one-sigma uncertainties from column {sigma_column!r} of the source"
    elif assumed_sigma is not None:
        ds.columns["sigma"] = np.broadcast_to(np.asarray(assumed_sigma, float), (len(ds),)).copy()
        ds.uncertainty_note = assumed_note or f"assumed uncertainty {assumed_sigma} (the source gives none)"
    return ds


def read_config(config_path, text=None):
    """A fit's TOML config: (parsed dict, its text, the folder its data paths are
    relative to). ``text`` overrides the file's content (``predict`` rebuilds a fit
    from the text stored in its results file)."""
    import tomllib

    config_path = Path(config_path)
    text = config_path.read_text() if text is None else text
    return tomllib.loads(text), text, config_path.parent
