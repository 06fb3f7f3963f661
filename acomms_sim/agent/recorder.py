"""What a run keeps of its vehicles: sampled states, estimates and the formation log.

Lives here: ``Sample`` (one output period's states and estimates, handed whole to a sink),
``Recorder``, which assembles each sample as the fleet reports it (``states``, then
``estimates`` per observer, then ``emit``) and each formation update's agreement (``plans``),
and hands them to its ``sink``: by default a ``MemorySink``, plain lists kept until the end
(``state_rows``: per sample and vehicle, time, id, the 12 states, then the set-point the
autopilot tracks, x y z yaw, and the target's row; ``estimate_blocks``: per sample and
observer, the subjects, their estimated positions, the upper triangle of their position
covariances, and their true positions; ``formation_log``: per formation update, time, whether
every agent that planned agrees). The runner attaches a sink that streams the tables to disk
(``trace.tables.TableSink``), so a run's memory does not grow with its length. Not here: the
tables, the metrics (``acomms_sim.trace.tables``, ``acomms_sim.analysis``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from acomms_sim.target import TargetPath

EstimateBlock = tuple[str, Sequence[str], NDArray[np.float64], NDArray[np.float64],
                      NDArray[np.float64]]
"""One observer's estimates: ``(observer, subjects, positions (m, 3), covariances (m, 6: xx yy
zz xy xz yz), truths (m, 3))``."""


@dataclass(slots=True)
class Sample:
    """What the fleet records once per output period (``output.state_rate``).

    Attributes
    ----------
    t : float
        s.
    ids : list of str
        The vehicles, in agent order (the same list at every sample).
    x : ndarray, shape (n, 12)
        Each vehicle's true state ``x y z roll pitch yaw u v w p q r``.
    ref : ndarray, shape (n, 4)
        The set-point each autopilot tracks: ``x y z yaw``.
    target : ndarray, shape (12,)
        The target as a state row: its position, the yaw of its horizontal velocity (0 at
        rest), its horizontal speed as ``u`` and vertical speed as ``w``, the rest 0.
    estimates : list of EstimateBlock
        One per observer that reported estimates, in agent order.
    stacked : tuple, optional
        Every observer's estimates as one block ``(layout, positions (M, 3), covariances (M,
        6), truths (M, 3))``, ``layout`` an ``EstimateLayout`` (the fleet's batched estimates,
        ``Recorder.estimates_stacked``): what a sink that declares ``takes_stacked = True``
        receives instead of ``estimates``; for any other sink the recorder splits it into
        ``estimates`` first.
    rows : ndarray, shape (n + 1, 16), optional
        The sample as states.parquet's rows, in agent order then the target's: ``x`` and
        ``ref`` side by side, the target's state row with a NaN set-point. The recorder's
        samples have it, and their ``x``, ``ref`` and ``target`` are views of it (one array a
        sample, written once); a sample built without it leaves it None.
    """

    t: float
    ids: list[str]
    x: NDArray[np.float64]
    ref: NDArray[np.float64]
    target: NDArray[np.float64]
    estimates: list[EstimateBlock] = field(default_factory=list)
    rows: NDArray[np.float64] | None = None
    stacked: tuple[Any, ...] | None = None

    def blocks(self) -> list[EstimateBlock]:
        """``estimates``, then ``stacked`` split observer by observer (``EstimateLayout.split``):
        every observer's block, whichever way they came."""
        if self.stacked is None:
            return self.estimates
        layout, positions, cov6, truths = self.stacked
        return self.estimates + layout.split(positions, cov6, truths)


@dataclass(frozen=True, eq=False)
class EstimateLayout:
    """Which rows of a stacked block of estimates are whose (fixed for a run): ``blocks``, per
    observer in agent order, ``(observer, subjects, lo, hi)``, its subjects' rows ``lo:hi``;
    ``observers`` and ``subjects``, the names row by row."""

    blocks: tuple[tuple[str, tuple[str, ...], int, int], ...]

    @property
    def observers(self) -> list[str]:
        return [o for o, subjects, _, _ in self.blocks for _ in subjects]

    @property
    def subjects(self) -> list[str]:
        return [s for _, subjects, _, _ in self.blocks for s in subjects]

    @property
    def rows(self) -> int:
        return self.blocks[-1][3] if self.blocks else 0

    def split(self, positions: NDArray[np.float64], cov6: NDArray[np.float64],
              truths: NDArray[np.float64]) -> list[EstimateBlock]:
        """The stacked block as one ``EstimateBlock`` per observer (views)."""
        return [(o, list(subjects), positions[lo:hi], cov6[lo:hi], truths[lo:hi])
                for o, subjects, lo, hi in self.blocks]


class RecordSink(Protocol):
    """Where a recorder's samples and formation agreements go.

    A sink may also have ``sample_parts(t, rows, stacked)``: a sample with stacked estimates
    given as its parts (``Sample.t``, ``rows`` and ``stacked``), which the recorder then calls
    instead of making the ``Sample`` (``trace.tables.TableSink``'s)."""

    def sample(self, s: Sample) -> None: ...

    def formation(self, t: float, agreed: bool) -> None: ...


class MemorySink:
    """Keeps the recordings in lists (the default, for scripts that read them after
    ``World.run``): ``state_rows``, ``estimate_blocks`` and ``formation_log`` (see the module
    docstring). Memory grows with the run."""

    takes_stacked = True
    """A sample's stacked estimates are kept as they come and split into blocks when
    ``estimate_blocks`` is read (``Recorder.emit`` splits them for a sink without this)."""

    def __init__(self) -> None:
        self._rows: list[tuple[Any, ...]] = []
        self._samples: list[Sample] = []  # not yet turned into rows (``state_rows`` does)
        self._blocks: list[tuple[Any, ...]] = []
        self._unsplit: list[Sample] = []  # not yet in ``_blocks`` (``estimate_blocks`` does)
        self.formation_log: list[tuple[float, bool]] = []

    def sample(self, s: Sample) -> None:
        # its arrays are the sample's own (copies of the fleet's)
        self._samples.append(s)
        self._unsplit.append(s)

    @property
    def estimate_blocks(self) -> list[tuple[Any, ...]]:
        """Per sample, ``(t, observer, subjects, positions, cov6, truths)`` per observer that
        reported estimates (``EstimateBlock``), in sample order then agent order.

        Built when first read after new samples, as ``Recorder.emit`` would have split them
        for a sink that does not take stacked estimates (the same blocks, in the same order)."""
        if self._unsplit:
            blocks = self._blocks
            for smp in self._unsplit:
                t = smp.t
                blocks += [(t, *block) for block in smp.blocks()]
            self._unsplit.clear()
        return self._blocks

    @property
    def state_rows(self) -> list[tuple[Any, ...]]:
        """Per sample, one row per vehicle ``(t, id, x (12), ref x y z yaw)`` and the target's
        (its state row, see ``Sample``; a NaN set-point), in sample order.
        Built when first read after new samples (a run that never reads them does not pay for
        the tuples)."""
        if self._samples:
            nan4 = [math.nan] * 4
            for smp in self._samples:
                t = smp.t
                for a, x, ref in zip(smp.ids, smp.x.tolist(), smp.ref.tolist(), strict=True):
                    self._rows.append((t, a, *x, *ref))
                self._rows.append((t, "target", *smp.target.tolist(), *nan4))
            self._samples.clear()
        return self._rows

    def formation(self, t: float, agreed: bool) -> None:
        self.formation_log.append((t, agreed))


class Recorder:
    """The recordings of one run's vehicles, handed to ``sink``.

    Parameters
    ----------
    ids : sequence of str
        The vehicles, in agent order.
    target : TargetPath
    agreement_tolerance_rad : float
        Two views of the formation agree when every slot is this close.
    sink : RecordSink, optional
        Default: a ``MemorySink``. Replace ``sink`` before the run to stream elsewhere.
    """

    def __init__(self, ids: Sequence[str], target: TargetPath,
                 agreement_tolerance_rad: float, sink: RecordSink | None = None) -> None:
        self.ids = list(ids)
        self.target = target
        self.tolerance = agreement_tolerance_rad
        self.sink: RecordSink = sink if sink is not None else MemorySink()
        self._pending: Sample | None = None
        n = len(self.ids)
        # a sample's x, ref and target as views of its rows (the index tuples made once)
        self._views = ((slice(0, n), slice(0, 12)), (slice(0, n), slice(12, 16)),
                       (n, slice(0, 12)))
        # compiled (imported here: importing the agent package should not load numba)
        from acomms_sim.agent.control.compiled import record_sample, sample_rows

        self._sample_rows, self._record_sample = sample_rows, record_sample
        self._target_floats = getattr(target, "state_floats", None)

    def states(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64]) -> None:
        """Begin the sample at ``t``: the true states ``x`` (n, 12), the set-points ``ref``
        (n, 12; x y z and yaw are kept) and the target."""
        self._pending = self._sample(t, x, ref)

    def _sample(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64]) -> Sample:
        rows = self._rows(t, x, ref)
        vx_, vref, vtarget = self._views
        return Sample(t, self.ids, rows[vx_], rows[vref], rows[vtarget], rows=rows)

    def _rows(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64]
              ) -> NDArray[np.float64]:
        """The sample's rows (``Sample.rows``)."""
        px, py, pz, yaw, speed, vz = self._target_row(t)
        rows = np.empty((len(x) + 1, 16))
        # x and ref's x y z yaw side by side, then the target's row (see ``Sample``), in one
        # compiled call (five numpy assignments: this method 6.7-7.0 -> 4.6-5.1 us at three
        # agents, docs/performance.md)
        self._sample_rows(x, ref, px, py, pz, yaw, speed, vz, rows)
        return rows

    def _target_row(self, t: float) -> tuple[float, float, float, float, float, float]:
        """The target's floats in its states row: x, y, z, the yaw of its velocity (0 at
        rest), its horizontal speed (as u) and its vertical speed (as w)."""
        floats = self._target_floats
        if floats is not None:  # (the same floats, without the arrays of ``state``)
            px, py, pz, vx, vy, vz = floats(t)
        else:
            tpos, tvel = self.target.state(t)
            px, py, pz = tpos.tolist()
            vx, vy, vz = tvel.tolist()
        speed = math.hypot(vx, vy)
        return px, py, pz, math.atan2(vy, vx) if speed > 0 else 0.0, speed, vz

    def record_stacked(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64],
                       layout: EstimateLayout, positions: NDArray[np.float64],
                       cov6: NDArray[np.float64], truths: NDArray[np.float64]) -> None:
        """``states``, ``estimates_stacked`` and ``emit`` in one (the fleet's record with
        its batched estimates): the same sample to the sink, or its parts to a sink that
        takes them (``sample_parts``, see ``RecordSink``)."""
        sink = self.sink
        parts = getattr(sink, "sample_parts", None)
        if parts is not None:
            parts(t, self._rows(t, x, ref), (layout, positions, cov6, truths))
            return
        self._pending = self._sample(t, x, ref)
        self._pending.stacked = (layout, positions, cov6, truths)
        self.emit()

    def record_batch(self, t: float, x: NDArray[np.float64], ref: NDArray[np.float64],
                     pending: Callable[[float], tuple[Any, ...] | None],
                     rows: NDArray[np.intp], layout: EstimateLayout) -> bool:
        """``record_stacked`` with the estimates still to be predicted and gathered:
        ``pending(t)`` gives a batch's ``(X, P, F, Q, predict)`` or None
        (``behaviour.paper.PaperEstimates.pending``), ``rows`` each filter's subject in ``x``.
        The prediction, the estimates, their truths and the sample's rows in one compiled call
        (``compiled.record_sample``: the same bits as ``stacked`` then ``record_stacked``),
        handed to a sink that takes parts. False, and nothing done, if this recorder cannot
        (its sink takes whole samples, or ``pending`` gives None): the caller records as
        before."""
        parts = getattr(self.sink, "sample_parts", None)
        if parts is None:
            return False
        work = pending(t)
        if work is None:
            return False
        px, py, pz, yaw, speed, vz = self._target_row(t)
        X, P, F, Q, predict = work
        m = len(X)
        out = np.empty((len(x) + 1, 16))
        positions, cov6, truths = np.empty((m, 3)), np.empty((m, 6)), np.empty((m, 3))
        self._record_sample(X, P, F, Q, predict, x, ref, rows, px, py, pz, yaw, speed, vz, out,
                            positions, cov6, truths)
        parts(t, out, (layout, positions, cov6, truths))
        return True

    def estimates(self, t: float, observer: str, subjects: Sequence[str],
                  positions: NDArray[np.float64], cov6: NDArray[np.float64],
                  truths: NDArray[np.float64]) -> None:
        """One observer's estimates, in the sample begun at ``t``."""
        assert self._pending is not None and self._pending.t == t, "estimates before states"
        self._pending.estimates.append((observer, subjects, positions, cov6, truths))

    def estimates_stacked(self, t: float, layout: EstimateLayout,
                          positions: NDArray[np.float64], cov6: NDArray[np.float64],
                          truths: NDArray[np.float64]) -> None:
        """Every observer's estimates at once, rows as ``layout`` says, in the sample begun at
        ``t`` (the same records as ``estimates`` observer by observer)."""
        assert self._pending is not None and self._pending.t == t, "estimates before states"
        self._pending.stacked = (layout, positions, cov6, truths)

    def emit(self) -> None:
        """Hand the sample begun by ``states`` to the sink."""
        if self._pending is not None:
            sample, self._pending = self._pending, None
            if sample.stacked is not None and not getattr(self.sink, "takes_stacked", False):
                sample.estimates, sample.stacked = sample.blocks(), None
            self.sink.sample(sample)

    def plans(self, t: float, views: Sequence[Any]) -> None:
        """The formation views (``Assignment``) the agents computed at ``t``, in agent order:
        whether they all agree with the first."""
        self.sink.formation(t, all(v.agrees_with(views[0], self.tolerance) for v in views))

    # -- what the default sink holds -------------------------------------------------------
    @property
    def state_rows(self) -> list[tuple[Any, ...]]:
        return self._memory().state_rows

    @property
    def estimate_blocks(self) -> list[tuple[Any, ...]]:
        return self._memory().estimate_blocks

    @property
    def formation_log(self) -> list[tuple[float, bool]]:
        return self._memory().formation_log

    def _memory(self) -> MemorySink:
        if not isinstance(self.sink, MemorySink):
            raise AttributeError("the recordings went to the recorder's sink, "
                                 f"{type(self.sink).__name__}, not to memory")
        return self.sink
