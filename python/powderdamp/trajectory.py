"""Trajectories for ParaView and OVITO: frames of the particles every N steps.

- ``frames/frame_<step>.vtp``: VTK XML PolyData (ASCII), one vertex per particle with point
  data ``radius`` (m), ``velocity`` (m/s), ``angular_velocity`` (rad/s), ``group`` (−1 free)
  and ``coordination`` (contacts per particle); with the contact network, one line per contact
  with cell data ``normal_force`` and ``tangential_force`` (N). ``trajectory.pvd`` indexes the
  frames by time (s) for ParaView; it is rewritten atomically after each frame.
- ``trajectory.lammpstrj``: a LAMMPS-style text dump (appended) that OVITO reads: per frame
  ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS pp ff pp`` (x, y, z; the
  cells are periodic in x and z; ``ff ff ff`` for a collision),
  ``ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz`` (id from 1, type = group
  + 2: 1 for free particles). SI units throughout.

Every file is written with the standard library; the tests read them back with
``xml.etree`` and line by line.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .rundir import atomic_write


def _array(name: str, values: np.ndarray, components: int = 1, kind: str = "Float64") -> str:
    flat = " ".join(repr(float(v)) if kind == "Float64" else str(int(v)) for v in np.asarray(values).ravel())
    return f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfComponents="{components}" format="ascii">{flat}</DataArray>'


def _frames_up_to(lines: list[str], step: int) -> list[str]:
    """The lines of the dump's whole frames at steps up to ``step``, from the start: a frame
    is ``ITEM: TIMESTEP``, its step, ``ITEM: NUMBER OF ATOMS``, N, the box (four lines), the
    atoms' header and N rows; the first frame that is later or not whole (a kill while it was
    appended) ends what is kept."""
    kept, at = [], 0
    while at < len(lines):
        head = lines[at : at + 9]
        whole = (len(head) == 9 and head[0] == "ITEM: TIMESTEP\n" and head[2] == "ITEM: NUMBER OF ATOMS\n"
                 and head[8].startswith("ITEM: ATOMS") and all(x.endswith("\n") for x in head))
        try:
            k, n = (int(head[1]), int(head[3])) if whole else (0, 0)
        except ValueError:
            whole, k, n = False, 0, 0
        end = at + 9 + n
        if not whole or n < 0 or k > step or end > len(lines) or not lines[end - 1].endswith("\n"):
            break
        kept += lines[at:end]
        at = end
    return kept


class Trajectory:
    """Frames of one run in ``outdir`` (see the module doc); ``contact_network`` adds the
    contacts as lines."""

    def __init__(self, outdir: Path, group: np.ndarray, box: tuple[tuple[float, float], ...], contact_network: bool = False,
                 boundary: str = "pp ff pp"):
        self.outdir = Path(outdir)
        self.boundary = boundary
        self.frames_dir = self.outdir / "frames"
        self.group = np.asarray(group, dtype=np.int64)
        self.box = box
        self.contact_network = contact_network
        self.index: list[tuple[float, str]] = []
        self.steps: list[int] = []

    def resume(self, step: int) -> None:
        """Continue the frames of an interrupted run from its checkpoint at ``step``: frames
        written after it are dropped (the run writes them again), and with them a last frame
        of the dump torn by a kill while it was appended. A damaged index (``trajectory.pvd``,
        written whole, so only by something else) is refused (OSError naming it)."""
        import xml.etree.ElementTree as ET

        pvd, dump = self.outdir / "trajectory.pvd", self.outdir / "trajectory.lammpstrj"
        kept = _frames_up_to(dump.read_text().splitlines(keepends=True), step) if dump.exists() else None
        if pvd.exists():
            try:
                entries = [(int(Path(ds.get("file")).stem.removeprefix("frame_")), float(ds.get("timestep")), ds.get("file"))
                           for ds in ET.parse(pvd).getroot().iter("DataSet")]
            except (ET.ParseError, TypeError, ValueError) as e:
                raise OSError(0, f"is damaged ({e}): its frames cannot be continued; run the scenario again with --replace",
                              str(pvd)) from None
            # A frame the dump lost (torn while appended, the last thing a frame writes) is
            # dropped here too, so that the run writes it again.
            in_dump = None if kept is None else {int(kept[n + 1]) for n, line in enumerate(kept) if line == "ITEM: TIMESTEP\n"}
            for k, t, file in entries:
                if k <= step and (in_dump is None or k in in_dump):
                    self.index.append((t, file))
                    self.steps.append(k)
                else:
                    (self.outdir / file).unlink(missing_ok=True)
            atomic_write(pvd, self._pvd())
        if kept is not None:
            atomic_write(dump, "".join(kept))

    def write_final(self, system) -> Path:
        """Write the state at the end of the run as ``final.vtp`` (with the contact network)."""
        return atomic_write(self.outdir / "final.vtp", self._vtp(system, contacts=True))

    def write(self, system) -> Path:
        """Write the current state of ``system`` as the next frame."""
        step, t = system.steps, system.time
        name = f"frame_{step:012d}.vtp"
        self.frames_dir.mkdir(exist_ok=True)
        path = atomic_write(self.frames_dir / name, self._vtp(system, self.contact_network))
        self.index.append((t, f"frames/{name}"))
        self.steps.append(step)
        atomic_write(self.outdir / "trajectory.pvd", self._pvd())
        x, r = system.positions(), system.radii()
        self._dump(step, x, r, system.velocities(), system.omegas())
        return path

    def _vtp(self, system, contacts: bool) -> str:
        """The VTK XML PolyData text of the state of ``system``."""
        x, r = system.positions(), system.radii()
        v, w = system.velocities(), system.omegas()
        c = system.contacts()
        n = len(r)
        coordination = np.bincount(np.concatenate([c["i"], c["j"]]), minlength=n)
        lines = ""
        n_lines = 0
        if contacts:
            n_lines = len(c["i"])
            connectivity = np.column_stack([c["i"], c["j"]])
            lines = (
                "<Lines>" + _array("connectivity", connectivity, kind="Int64") + _array("offsets", 2 * np.arange(1, n_lines + 1), kind="Int64")
                + "</Lines><CellData>" + _array("normal_force", np.concatenate([np.zeros(n), c["normal_force"]]))
                + _array("tangential_force", np.concatenate([np.zeros(n), c["tangential_force"]])) + "</CellData>"
            )
        xml = (
            '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">'
            f'<PolyData><Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="{n_lines}" NumberOfStrips="0" NumberOfPolys="0">'
            "<Points>" + _array("positions", x, 3) + "</Points>"
            "<Verts>" + _array("connectivity", np.arange(n), kind="Int64") + _array("offsets", np.arange(1, n + 1), kind="Int64") + "</Verts>"
            + lines
            + "<PointData>" + _array("radius", r) + _array("velocity", v, 3) + _array("angular_velocity", w, 3)
            + _array("group", self.group, kind="Int64") + _array("coordination", coordination, kind="Int64") + "</PointData>"
            "</Piece></PolyData></VTKFile>\n"
        )
        return xml

    def _pvd(self) -> str:
        rows = "".join(f'<DataSet timestep="{t!r}" group="" part="0" file={quoteattr(f)}/>' for t, f in self.index)
        return f'<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1"><Collection>{rows}</Collection></VTKFile>\n'

    def _dump(self, step, x, r, v, w) -> None:
        bounds = "\n".join(f"{float(lo)!r} {float(hi)!r}" for lo, hi in self.box)
        head = (
            f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(r)}\nITEM: BOX BOUNDS {self.boundary}\n{bounds}\n"
            "ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz\n"
        )
        table = np.column_stack([x, r, v, w]).tolist()
        rows = "".join(f"{k + 1} {self.group[k] + 2} " + " ".join(repr(c) for c in row) + "\n" for k, row in enumerate(table))
        with open(self.outdir / "trajectory.lammpstrj", "a") as f:
            f.write(head + rows)
            f.flush()
