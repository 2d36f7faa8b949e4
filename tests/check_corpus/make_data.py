"""Writes the small EMI files of the check corpus (run from the repository root).

``.venv/bin/python tests/check_corpus/make_data.py`` regenerates ``tests/check_corpus/data/``;
the files are committed so that the corpus needs nothing at test time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cellplan import model, ptp
from cellplan.io import emi
from cellplan.trajectory import Trajectory

DATA = Path(__file__).parent / "data"
UPRIGHT = [0.0, -90.0, 90.0, 0.0, -90.0, 0.0]
OUTREACHED = [0.0, 0.0, 0.0, 0.0, -90.0, 0.0]


def upright_to_outreached() -> Trajectory:
    """The thesis' R1 move on a KR30-3 (PTP, 100 %), 12 ms records."""
    robot = model.Robot(id="R1", model="KR30-3", source=model.SamplesSource(samples=[UPRIGHT]))
    moves = [model.PtpMove(ptp=UPRIGHT), model.PtpMove(ptp=OUTREACHED)]
    program = model.ProgramSource(program=moves)
    return ptp.generate(program, ptp.axes_for(robot))


def main() -> None:
    DATA.mkdir(exist_ok=True)
    traj = upright_to_outreached()
    good = emi.dumps(traj)
    (DATA / "move.emi").write_text(good)
    back = Trajectory.on_grid(traj.positions_deg[::-1])
    (DATA / "move_back.emi").write_text(emi.dumps(back))
    crc_line = next(line for line in good.splitlines() if line.startswith("CRC"))
    (DATA / "stale_crc.emi").write_text(good.replace(crc_line, "CRC = 12345"))
    lines = good.splitlines()
    lines[9] = lines[9].replace(lines[9].split()[2], "-9O.0", 1)  # letter O for zero, line 10
    (DATA / "bad_number.emi").write_text("\n".join(lines) + "\n")
    shifted = traj.positions_deg + np.array([0.0, -50.0, 0.0, 0.0, 0.0, 0.0])
    (DATA / "out_of_range.emi").write_text(emi.dumps(Trajectory.on_grid(shifted)))
    fast = traj.positions_deg[::2]  # the same path in half the time: twice the speed
    (DATA / "too_fast.emi").write_text(emi.dumps(Trajectory.on_grid(fast)))


if __name__ == "__main__":
    main()
