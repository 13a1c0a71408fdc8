"""A CSV logger that a resumed run continues instead of deleting.

Lightning's CSVLogger deletes ``metrics.csv`` when its folder is not empty
("Previous log files in this directory will be deleted"), so ``ckpt_path=last``
used to throw away every row before the resume. This one keeps the rows
logged up to the checkpoint the run resumes from and appends after them; rows
the killed run logged after that checkpoint are dropped, since the resumed run
logs those steps again.
"""

from __future__ import annotations

import csv
import io
from typing import Any

from lightning.fabric.loggers.logger import rank_zero_experiment
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter

from tfa_lightning.core.files import write_text_atomic


def logged_before(row: dict[str, str], keep: tuple[int, int] | None) -> bool:
    """Whether a metrics.csv row was logged before the checkpoint ``keep`` = (epoch, step).

    ``step`` is Lightning's logging step (batches stepped, ``_batches_that_stepped``). Rows at the
    checkpoint's own step are its epoch's end-of-epoch metrics (kept) or the next epoch's first
    rows (dropped: an epoch-start row such as the learning rate carries no epoch, or a later one).
    """
    if keep is None:
        return False
    epoch, step = keep
    at = int(float(row["step"]))
    if at != step:
        return at < step
    return bool(row.get("epoch")) and int(float(row["epoch"])) <= epoch


class _ContinuingWriter(ExperimentWriter):
    def __init__(self, log_dir: str, keep: tuple[int, int] | None) -> None:
        self._keep = keep
        super().__init__(log_dir)

    def _check_log_dir_exists(self) -> None:  # called by the base __init__ instead of deleting metrics.csv
        if not self._fs.isfile(self.metrics_file_path):
            return
        with self._fs.open(self.metrics_file_path, "r", newline="") as f:
            reader = csv.DictReader(f)
            header = list(reader.fieldnames or [])
            rows = list(reader)
        kept = [r for r in rows if logged_before(r, self._keep)]
        if not kept:
            self._fs.rm_file(self.metrics_file_path)  # a fresh start (or nothing before the checkpoint)
            return
        if len(kept) != len(rows):
            buf = io.StringIO()
            writer = csv.DictWriter(buf, fieldnames=header)
            writer.writeheader()
            writer.writerows(kept)
            write_text_atomic(self.metrics_file_path, buf.getvalue())
        self.metrics_keys = header  # save() appends under this header (and rewrites it when keys are new)


class ContinuingCSVLogger(CSVLogger):
    """``CSVLogger`` whose ``metrics.csv`` continues across ``ckpt_path=last``.

    ``keep``: (epoch, step) of the checkpoint a resumed run starts from (train.py passes it);
    None for a fresh run, which starts a new file as Lightning's logger does.
    """

    def __init__(self, *args: Any, keep: tuple[int, int] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._keep = None if keep is None else (int(keep[0]), int(keep[1]))

    @property
    @rank_zero_experiment
    def experiment(self) -> ExperimentWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _ContinuingWriter(self.log_dir, self._keep)
        return self._experiment
