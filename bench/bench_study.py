"""Benchmark of studies at scale: the whole ``clot-ros study`` command on Dask workers.

Measures (stdout), each as the wall time of the whole command (start-up, cluster start and
plots included):

- scaling: the same study with ``--workers 1`` (in process) and ``--workers 2`` (embedded
  Dask cluster): speed-up and parallel efficiency t1 / (2 t2), and that both wrote the same
  results.csv (bit for bit);
- the paper-scale study: 26 frequencies (20:45:1) x 6 clots x 40 minutes, averaged, on 2
  workers (target: <= 5 minutes on a 2-core machine) and the simulated time per wall second.

Run: ``python bench/bench_study.py [--quick]`` (``--quick``: scaling only).
"""

import argparse
from pathlib import Path
import subprocess
import sys
import tempfile
import time

SCALING_STUDY = ['--vary', 'frequency_hz=28:42:2', '--trials', '3', '--duration-s', '2400']
PAPER_STUDY = ['--vary', 'frequency_hz=20:45:1', '--trials', '6', '--duration-s', '2400']
PAPER_TRIALS = 26 * 6
PAPER_TARGET_S = 300.0


def study_wall_s(args: list[str], directory: Path, workers: int) -> float:
    command = [sys.executable, '-m', 'clot_ros', 'study', *args, '-o', str(directory),
               '--workers', str(workers), '--quiet']
    start = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='scaling only')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        one = study_wall_s(SCALING_STUDY, root / 'one', 1)
        two = study_wall_s(SCALING_STUDY, root / 'two', 2)
        same = (root / 'one' / 'results.csv').read_bytes() == (root / 'two' /
                                                               'results.csv').read_bytes()
        print(f'scaling, 8 points x 3 clots x 40 min (averaged): 1 worker {one:.1f} s, '
              f'2 workers {two:.1f} s: speed-up {one / two:.2f}x, efficiency '
              f'{one / (2 * two):.0%}; results identical: {same}', flush=True)
        if args.quick:
            return
        wall = study_wall_s(PAPER_STUDY, root / 'paper', 2)
        simulated = PAPER_TRIALS * 2400.0
        print(f'paper-scale study, 26 frequencies x 6 clots x 40 min on 2 workers: '
              f'{wall:.0f} s wall (target <= {PAPER_TARGET_S:.0f} s) = '
              f'{simulated / wall:.0f}x real time', flush=True)


if __name__ == '__main__':
    main()
