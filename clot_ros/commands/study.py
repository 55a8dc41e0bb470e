"""``clot-ros study``: a design study over any model values, resumable, on Dask.

``clot-ros study --vary frequency_hz=20:45:5 --vary robot.tail_pitch_m=300e-6,580e-6
--vary lytic_concentration_iu_per_ml=0,15000,150000 --trials 6 --duration-s 2400 -o study/``
runs every combination of the varied values (a *point*) on ``--trials`` clots (seeds S ..
S + N - 1, the same clots at every point). NAME is an input (``frequency_hz``,
``flow_rate_ml_per_h``, ``lytic_concentration_iu_per_ml``: the pump's flow and the agent's
concentration make the dose, so dose x frequency is a study of two inputs) or a dotted key
of config/rig.yaml spelled as in that file (``robot.tail_pitch_m``); values are
``START:STOP:STEP`` (inclusive) or a comma list, checked against the schema's ranges
(clot_ros.physics.config) before anything runs. ``--vary FILE.yaml`` reads the same from a
YAML mapping ``NAME: SPEC`` (a string as above, or a list of values). Inputs not varied take
``--frequency-hz``, ``--flow-rate-ml-per-h`` and ``--lytic-concentration-iu-per-ml``.

The output directory holds ``study.json`` (the study's definition), ``points.jsonl`` (one
line per finished point, appended and flushed to disk as each point completes),
``results.csv`` (tidy: one row per point and clot: the varied NAMEs as given, ``seed``,
removal rate, v/v0, step-out and contact at the end), ``summary.csv`` (per point: mean, SD
and n of the removal rate and v/v0) and plots: removal rate vs each varied value and a heat
map for each pair of varied values. A study stopped by Ctrl-C, a lost worker or a killed
cluster continues where it stopped when the same command is run again: finished points are
read back, never recomputed. A different study in the same directory is refused.
"""

import argparse
import csv
import difflib
import hashlib
import itertools
import json
import math
import os
from pathlib import Path
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _outputs as outputs
from clot_ros.commands import _parallel as parallel

if TYPE_CHECKING:
    from clot_ros.physics.config import RigConfig
    from clot_ros.physics.experiments import Trial

INPUTS = ('frequency_hz', 'flow_rate_ml_per_h', 'lytic_concentration_iu_per_ml')
DEFAULT_FREQUENCY_HZ = 35.0  # the paper's peak
STUDY_FILE = 'study.json'
POINTS_FILE = 'points.jsonl'
RESULTS_FILE = 'results.csv'
SUMMARY_FILE = 'summary.csv'
RESULT_COLUMNS = ('removal_rate_mm3_per_min', 'volume_ratio', 'stepped_out', 'in_contact')
PLOT_DPI = 150


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from clot_ros.commands.sweep import add_integration_argument

    parser.add_argument('--vary', action='append', required=True, metavar='NAME=SPEC|FILE',
                        help='NAME=START:STOP:STEP or NAME=v1,v2,...; NAME an input '
                             f'({", ".join(INPUTS)}) or a dotted key of rig.yaml; or a YAML '
                             'file of NAME: SPEC (repeatable: every combination runs)')
    parser.add_argument('--trials', type=int, default=1, metavar='N',
                        help=f'clots per point (seeds S .. S+N-1; at most {limits.MAX_TRIALS})')
    parser.add_argument('--duration-s', type=float, required=True, metavar='T',
                        help=f'simulated seconds per trial (at most {limits.MAX_DURATION_S:g})')
    parser.add_argument('--seed', type=int, default=0, metavar='S', help='first seed (0)')
    parser.add_argument('-o', '--output', required=True, metavar='DIR',
                        help='output directory; rerun with the same one to resume')
    parser.add_argument('--frequency-hz', type=float, default=DEFAULT_FREQUENCY_HZ,
                        metavar='F', help='frequency when not varied (default 35)')
    parser.add_argument('--flow-rate-ml-per-h', type=float, default=None, metavar='Q',
                        help='pump flow when not varied (default: config validation)')
    parser.add_argument('--lytic-concentration-iu-per-ml', type=float, default=0.0,
                        metavar='C', help='agent concentration when not varied (default 0)')
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_integration_argument(parser)
    parallel.add_arguments(parser)


# -- the study's definition ----------------------------------------------------------------

def _scalar(text: str) -> Any:
    """Read a list item as a number (``300e-6`` too, a string to YAML), else as YAML."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    from clot_ros.input_files import load_yaml
    from clot_ros.schema import ConfigError
    try:
        return load_yaml(text, '--vary')
    except ConfigError:
        return text


def parse_values(name: str, spec: Any) -> list[Any]:
    """Values of one ``--vary``: START:STOP:STEP, a comma list, or a YAML list."""
    shown = f'--vary {name}={spec}'
    if isinstance(spec, list):
        values = [_scalar(v) if isinstance(v, str) else v for v in spec]
    elif isinstance(spec, str) and ':' in spec:
        try:
            start, stop, step = (float(p) for p in spec.split(':'))
        except ValueError:
            raise UserError(f'{shown}: expected START:STOP:STEP (numbers)') from None
        if not (all(math.isfinite(v) for v in (start, stop, step)) and step > 0
                and stop >= start):
            raise UserError(f'{shown}: need START <= STOP and STEP > 0')
        count = limits.grid_size(start, stop, step)
        if count > limits.MAX_FREQUENCY_POINTS:
            raise UserError(f'{shown}: {limits.count_text(count)} values, above the limit of '
                            f'{limits.MAX_FREQUENCY_POINTS}')
        from clot_ros.physics.experiments import frequency_grid
        values = list(frequency_grid(start, stop, step))
    elif isinstance(spec, (str, int, float, bool)):
        values = [_scalar(p.strip()) for p in str(spec).split(',') if p.strip()]
    else:
        raise UserError(f'{shown}: expected START:STOP:STEP or v1,v2,...')
    if not values:
        raise UserError(f'{shown}: no values')
    if len(values) > limits.MAX_FREQUENCY_POINTS:
        raise UserError(f'{shown}: {len(values)} values, above the limit of '
                        f'{limits.MAX_FREQUENCY_POINTS}')
    if len(set(map(repr, values))) != len(values):
        raise UserError(f'{shown}: a value is given twice')
    return values


def read_vary(texts: list[str]) -> dict[str, list[Any]]:
    """NAME -> values, in the order given (``--vary`` options and YAML files)."""
    varied: dict[str, list[Any]] = {}
    for text in texts:
        pairs: list[tuple[str, Any]]
        if '=' in text:
            name, _, spec = text.partition('=')
            pairs = [(name.strip(), spec.strip())]
        elif text.endswith(('.yaml', '.yml', '.json')):
            from clot_ros.schema import ConfigError, read_yaml_mapping
            try:
                raw = read_yaml_mapping(Path(text))
            except ConfigError as exc:
                raise UserError(f'--vary {exc}') from None
            pairs = [(str(k), v) for k, v in raw.items()]
        else:
            raise UserError(f'--vary {text}: expected NAME=SPEC or a YAML file')
        for name, spec in pairs:
            if name in varied:
                raise UserError(f'--vary {name}: varied twice')
            varied[name] = parse_values(name, spec)
    return varied


def _config_keys(mapping: Any, prefix: str = '') -> dict[str, Any]:
    keys: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            keys.update(_config_keys(value, f'{prefix}{key}.'))
        else:
            keys[f'{prefix}{key}'] = value
    return keys


def check_varied(config: 'RigConfig', varied: dict[str, list[Any]]) -> dict[str, list[Any]]:
    """Check every name and value (one line naming the key and its range); returns values."""
    from clot_ros.schema import ConfigError, as_mapping

    keys = _config_keys(as_mapping(config))
    checked: dict[str, list[Any]] = {}
    for name, values in varied.items():
        if name in INPUTS:
            checked[name] = [_check_input(name, v) for v in values]
            continue
        if name not in keys:
            leaf = name.rsplit('.', 1)[-1]
            close = (difflib.get_close_matches(name, [*INPUTS, *keys], n=1)
                     or [k for k in keys if k.rsplit('.', 1)[-1].endswith(leaf)][:1])
            hint = f' (did you mean {close[0]}?)' if close else ''
            raise UserError(f'--vary {name}: not an input ({", ".join(INPUTS)}) nor a key of '
                            f'rig.yaml{hint}')
        current = keys[name]
        out = []
        for value in values:
            if (isinstance(current, int) and not isinstance(current, bool)
                    and isinstance(value, float) and value.is_integer()):
                value = int(value)
            try:
                config.replace_values({name: value})
            except ConfigError as exc:
                raise UserError(f'--vary {exc}') from None
            out.append(value)
        checked[name] = out
    return checked


def _check_input(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f'--vary {name}: {value!r} is not a number')
    value = float(value)
    if name == 'frequency_hz':
        if not (math.isfinite(value) and abs(value) <= limits.MAX_FREQUENCY_HZ):
            raise UserError(f'--vary frequency_hz = {value:g} is out of range '
                            f'[-{limits.MAX_FREQUENCY_HZ:g}, {limits.MAX_FREQUENCY_HZ:g}] (Hz)')
    elif not (math.isfinite(value) and value >= 0.0):
        raise UserError(f'--vary {name} = {value:g} is out of range [0, inf)')
    return value


def _read_bytes(path: Path) -> bytes:
    from clot_ros.input_files import read_bytes
    from clot_ros.schema import ConfigError
    try:
        return read_bytes(path)
    except ConfigError as exc:
        raise UserError(str(exc)) from None


def point_key(values: tuple[Any, ...]) -> str:
    return json.dumps(list(values))


# -- the store: study.json + points.jsonl ---------------------------------------------------

LOCK_FILE = '.lock'


def lock_directory(directory: Path) -> Any:
    """Hold an exclusive lock on the study directory (UserError if another run holds it).

    Return the open lock file; the lock lasts until it is closed or the process ends.
    """
    import fcntl
    try:
        stream = open(directory / LOCK_FILE, 'a')  # noqa: SIM115 - held for the whole run
    except OSError as exc:
        raise UserError(f'-o {directory}: cannot lock ({exc.strerror})') from None
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        stream.close()
        raise UserError(f'-o {directory}: another study is running in this directory '
                        '(wait for it, or use another directory)') from None
    return stream


def open_store(directory: Path, definition: dict[str, Any]
               ) -> tuple[dict[str, list[dict[str, Any]]], Any]:
    """Create the directory or resume it, locked; return the finished points and the lock.

    The finished points map key -> trial rows; the lock is held until the returned file is
    closed.
    """
    from clot_ros.input_files import load_json, read_text
    from clot_ros.schema import ConfigError

    study_file = directory / STUDY_FILE
    if not study_file.exists() and not study_file.is_symlink():
        outputs.check_output_directory('-o', str(directory), force=False)
        directory.mkdir(parents=True, exist_ok=True)
    lock = lock_directory(directory)
    try:
        if not study_file.exists() and not study_file.is_symlink():
            outputs.write_text_atomically(study_file, json.dumps(definition, indent=1) + '\n',
                                          False)
            return {}, lock
        try:
            stored = load_json(read_text(study_file), str(study_file))
        except ConfigError as exc:
            raise UserError(f'-o {directory}: {exc}') from None
        if not isinstance(stored, dict):
            raise UserError(f'-o {directory}: {study_file}: not a JSON object (a damaged '
                            'study definition; use another directory)')
        if stored != definition:
            changed = sorted(k for k in set(stored) | set(definition)
                             if stored.get(k) != definition.get(k))
            raise UserError(f'-o {directory}: holds a different study (differs in '
                            f'{", ".join(changed)}); use another directory')
        return read_points(directory / POINTS_FILE, definition['trials']), lock
    except BaseException:
        lock.close()
        raise


def read_points(path: Path, trials: int) -> dict[str, list[dict[str, Any]]]:
    """Finished points (each with all ``trials`` trials); a torn last line is ignored.

    A torn last line is what a kill while writing leaves (no newline at its end); any other
    line that does not read is a UserError naming the file and the line.
    """
    from clot_ros.input_files import MAX_RESUME_FILE_BYTES, load_json, read_text
    from clot_ros.schema import ConfigError

    points: dict[str, list[dict[str, Any]]] = {}
    if not path.exists() and not path.is_symlink():
        return points
    try:
        text = read_text(path, MAX_RESUME_FILE_BYTES)
    except ConfigError as exc:
        raise UserError(str(exc)) from None
    lines = text.split('\n')
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        where = f'{path} line {number}'
        torn = number == len(lines)  # the last line, without its newline
        try:
            record = load_json(line, where)
        except ConfigError as exc:
            if torn:
                continue
            raise UserError(f'{exc} (a damaged resume file: remove the line to recompute '
                            'that point)') from None
        rows = record.get('trials') if isinstance(record, dict) else None
        if not isinstance(record, dict) or not isinstance(record.get('key'), str) or \
                not isinstance(rows, list) or \
                not all(isinstance(r, dict) and set(RESULT_COLUMNS) <= set(r) and 'seed' in r
                        for r in rows):
            if torn:
                continue
            raise UserError(f'{where}: not a finished point ({{"key": ..., "trials": [...]}}; '
                            'a damaged resume file: remove the line to recompute that point)')
        if len(rows) == trials:  # a point is finished only with all its trials
            points[record['key']] = rows
    return points


def append_point(path: Path, key: str, rows: list[dict[str, Any]]) -> None:
    """Append one finished point and flush it to disk (after a torn line: on a new line)."""
    torn = path.exists() and path.stat().st_size > 0 and not path.read_bytes().endswith(b'\n')
    with path.open('a') as stream:
        stream.write(('\n' if torn else '') + json.dumps({'key': key, 'trials': rows}) + '\n')
        stream.flush()
        os.fsync(stream.fileno())


# -- the run ---------------------------------------------------------------------------------

def run(args: argparse.Namespace) -> int:
    from clot_ros.physics.config import default_config_path, load_rig_config
    from clot_ros.schema import ConfigError

    limits.check_duration('--duration-s', args.duration_s)
    limits.check_trials('--trials', args.trials)
    limits.check_seed('--seed', args.seed, args.trials)
    rig_path = Path(args.config) if args.config else default_config_path()
    try:
        config = load_rig_config(rig_path)
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    varied = check_varied(config, read_vary(args.vary))
    names = list(varied)
    grid = list(itertools.product(*varied.values()))
    simulations = len(grid) * args.trials
    if simulations > limits.MAX_SIMULATIONS:
        raise UserError(f'--vary x --trials {args.trials}: {simulations} simulations, above '
                        f'the limit of {limits.MAX_SIMULATIONS}')
    flow = (config.validation.flow_rate_ml_per_h if args.flow_rate_ml_per_h is None
            else args.flow_rate_ml_per_h)
    fixed = {'frequency_hz': _check_input('frequency_hz', args.frequency_hz),
             'flow_rate_ml_per_h': _check_input('flow_rate_ml_per_h', flow),
             'lytic_concentration_iu_per_ml': _check_input(
                 'lytic_concentration_iu_per_ml', args.lytic_concentration_iu_per_ml)}
    definition = {
        'vary': {n: varied[n] for n in names}, 'trials': args.trials,
        'duration_s': args.duration_s, 'seed': args.seed, 'integration': args.integration,
        'inputs': {k: v for k, v in fixed.items() if k not in varied},
        'config_sha256': hashlib.sha256(_read_bytes(rig_path)).hexdigest()}
    directory = Path(args.output)
    done, lock = open_store(directory, definition)
    with lock:
        return _run_points(args, directory, config, names, grid, fixed, done)


def _run_points(args: argparse.Namespace, directory: Path, config: 'RigConfig',
                names: list[str], grid: list[tuple[Any, ...]], fixed: dict[str, Any],
                done: dict[str, list[dict[str, Any]]]) -> int:
    from clot_ros.physics import experiments

    todo = [values for values in grid if point_key(values) not in done]
    calls: list[tuple[RigConfig, Trial]] = []
    owner: list[tuple[str, int]] = []
    for values in todo:
        point = dict(zip(names, values))
        inputs = {k: point.get(k, v) for k, v in fixed.items()}
        overrides = {k: v for k, v in point.items() if k not in INPUTS}
        point_config = config.replace_values(overrides) if overrides else config
        for k in range(args.trials):
            calls.append((point_config, experiments.Trial(
                inputs['frequency_hz'], args.duration_s, args.seed + k,
                inputs['flow_rate_ml_per_h'], inputs['lytic_concentration_iu_per_ml'],
                integration=args.integration)))
            owner.append((point_key(values), k))
    if not args.quiet:
        print(f'study: {len(grid)} points x {args.trials} trials, {len(done)} points already '
              f'in {directory}', file=sys.stderr)
    pending: dict[str, list[Any]] = {point_key(v): [None] * args.trials for v in todo}
    stopped: BaseException | None = None
    try:
        with parallel.pool_from_args(args, 'study') as pool:
            for index, result in pool.run(experiments.run_trial_of, calls):
                key, k = owner[index]
                rows = pending[key]
                rows[k] = {'seed': args.seed + k, **_result_row(result)}
                if all(r is not None for r in rows):
                    append_point(directory / POINTS_FILE, key, rows)
                    done[key] = rows
                    del pending[key]
    except (KeyboardInterrupt, parallel.ClusterLost) as exc:
        stopped = exc
    write_tables(directory, names, grid, done)
    if stopped is not None:
        where = (f'{len(done)} of {len(grid)} points done and stored in {directory}; run the '
                 'same command again to continue')
        if isinstance(stopped, parallel.ClusterLost):
            raise parallel.ClusterLost(f'{stopped}; {where}') from None
        raise KeyboardInterrupt(where) from None
    try:
        plots = write_plots(directory, names, grid, done)
    except OSError as exc:
        raise UserError(f'{outputs.write_error(directory, exc)} (tables are written)') from None
    if not args.quiet:
        print(f'study: {directory / RESULTS_FILE}, {directory / SUMMARY_FILE}, '
              f'{len(plots)} plot(s)', file=sys.stderr)
    return 0


def _result_row(result: Any) -> dict[str, Any]:
    return {'removal_rate_mm3_per_min': result.removal_rate_mm3_per_min,
            'volume_ratio': result.volume_ratio, 'stepped_out': result.stepped_out,
            'in_contact': result.in_contact}


# -- tables and plots ------------------------------------------------------------------------

def summarise(rows: list[dict[str, Any]], column: str) -> tuple[float, float, int]:
    values = [float(r[column]) for r in rows]
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return mean, sd, n


def write_tables(directory: Path, names: list[str], grid: list[tuple[Any, ...]],
                 done: dict[str, list[dict[str, Any]]]) -> None:
    """results.csv and summary.csv of the finished points, in grid order."""
    finished = [v for v in grid if point_key(v) in done]

    def write_results(path: Path) -> None:
        with path.open('w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow([*names, 'seed', *RESULT_COLUMNS])
            for values in finished:
                for row in done[point_key(values)]:
                    writer.writerow([*values, row['seed'], *(row[c] for c in RESULT_COLUMNS)])

    def write_summary(path: Path) -> None:
        with path.open('w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow([*names, 'n', 'removal_rate_mean_mm3_per_min',
                             'removal_rate_sd_mm3_per_min', 'volume_ratio_mean',
                             'volume_ratio_sd', 'stepped_out_fraction'])
            for values in finished:
                rows = done[point_key(values)]
                rate, rate_sd, n = summarise(rows, 'removal_rate_mm3_per_min')
                ratio, ratio_sd, _ = summarise(rows, 'volume_ratio')
                stepped = sum(bool(r['stepped_out']) for r in rows) / n
                writer.writerow([*values, n, rate, rate_sd, ratio, ratio_sd, stepped])

    outputs.write_atomically(directory / RESULTS_FILE, write_results, force=True)
    outputs.write_atomically(directory / SUMMARY_FILE, write_summary, force=True)


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def write_plots(directory: Path, names: list[str], grid: list[tuple[Any, ...]],
                done: dict[str, list[dict[str, Any]]]) -> list[Path]:
    """Plot removal rate vs each varied value (a line per other values), heat maps."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    means = {v: summarise(done[point_key(v)], 'removal_rate_mm3_per_min') for v in grid}
    written = []
    for i, name in enumerate(names):
        axis_values = sorted({v[i] for v in grid}, key=repr) if not _numeric(
            [v[i] for v in grid]) else sorted({v[i] for v in grid})
        others = [j for j in range(len(names)) if j != i]
        series = sorted({tuple(v[j] for j in others) for v in grid}, key=repr)
        fig, ax = plt.subplots(figsize=(9.6 if len(series) > 1 else 6.4, 4.0))
        for rest in series[:12]:  # more lines than that are unreadable: the heat maps show all
            xs, ys, es = [], [], []
            for x in axis_values:
                full = list(rest)
                full.insert(i, x)
                mean, sd, _ = means[tuple(full)]
                xs.append(x)
                ys.append(mean)
                es.append(sd)
            label = ', '.join(f'{names[j]}={_text(r)}' for j, r in zip(others, rest)) or None
            positions = xs if _numeric(xs) else list(range(len(xs)))
            ax.errorbar(positions, ys, yerr=es, fmt='o-', capsize=3, label=label)
        if not _numeric(axis_values):
            ax.set_xticks(range(len(axis_values)), [str(x) for x in axis_values])
        ax.axhline(0.0, color='0.6', linewidth=0.8)
        ax.set_xlabel(name)
        ax.set_ylabel('removal rate (mm³/min, mean ± SD)')
        if len(series) > 1:  # beside the axes, where it hides no point
            ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        written.append(_save(fig, directory / f'removal_rate_vs_{_file_name(name)}.png', plt))
    for i, j in itertools.combinations(range(len(names)), 2):
        xs = sorted({v[i] for v in grid}, key=lambda x: (str(type(x)), x))
        ys = sorted({v[j] for v in grid}, key=lambda x: (str(type(x)), x))
        table = np.full((len(ys), len(xs)), np.nan)
        counts = np.zeros_like(table)
        for values in grid:  # mean over the other varied values
            a, b = xs.index(values[i]), ys.index(values[j])
            mean = means[values][0]
            table[b, a] = mean if counts[b, a] == 0 else table[b, a] + mean
            counts[b, a] += 1
        table /= np.maximum(counts, 1)
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        image = ax.imshow(table, origin='lower', aspect='auto', cmap='viridis_r')
        ax.set_xticks(range(len(xs)), [_text(x) for x in xs])
        ax.set_yticks(range(len(ys)), [_text(y) for y in ys])
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        fig.colorbar(image, ax=ax, label='removal rate (mm³/min)')
        fig.tight_layout()
        written.append(_save(fig, directory / f'heatmap_{_file_name(names[i])}_'
                             f'{_file_name(names[j])}.png', plt))
    return written


def _text(value: Any) -> str:
    return f'{value:g}' if _numeric([value]) else str(value)


def _file_name(name: str) -> str:
    return name.replace('.', '_')


def _save(fig: Any, path: Path, plt: Any) -> Path:
    try:
        outputs.write_atomically(path, lambda t: fig.savefig(t, dpi=PLOT_DPI, format='png'),
                                 force=True)
    finally:
        plt.close(fig)
    return path
