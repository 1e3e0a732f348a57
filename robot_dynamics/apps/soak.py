"""The soak: the real-time loop and a recorder as real processes for minutes, sampled.

``simulated_plant`` (realtime, 1 kHz, UR5e), ``torque_controller`` (computed torque, wall clock),
``setpoint_generator`` (the UR5e tour, looping) and ``mcap_recorder`` (``joint_states``,
``effort_commands``, ``controller_state``, ``/diagnostics``) run as four processes. Every
``interval`` seconds the harness reads, for each process (and its children), the resident set
size (``VmRSS`` of ``/proc/PID/status``) and the CPU time (``utime + stime`` of
``/proc/PID/stat``): CPU share = CPU seconds / wall seconds over the interval (1.0 = one core).
The harness itself uses no ROS while the loop runs; afterwards it reads the bag: the plant's and
the controller's ``/diagnostics`` (loop statistics, counters; matched to the samples by receive
time), every ``joint_states`` / ``effort_commands`` value (finite?) and the publishers' sequence
numbers (a gap = a message the recorder never got: a loss).

QoS: every topic reliable; the loop's 1 kHz publishers keep ``DEPTH`` = 1000 messages
(``qos_depth``, ``command_qos_depth``, ``output_qos_depth``), the recorder its default
``queue_depth`` 1000 -- the depths doc/bags.md ("Measured") found to lose nothing.

Used by ``bench/bench_soak.py`` (10 minutes) and ``test/integration/test_soak.py`` (60 s). The
/proc readers are pure functions (Linux only); nothing here imports rclpy.
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from robot_dynamics.status_names import is_status_of

MODEL = 'ur5e'
DT = 0.001
DEPTH = 1000
# computed torque, w = 10 rad/s, critically damped (1/s^2, 1/s). Not the 20 rad/s of the demo: in
# real time on a loaded VM the plant's command_timeout (0.1 s) fires now and then; with zero torque
# as the timeout action (on_command_timeout:=zero_torque, the only one before the brake default)
# the arm falls, and the 20 rad/s recovery whipped the wrist joints past the plant's velocity bound
# (fault) in both runs; 10 rad/s did not (doc/soak.md). Not re-measured at 20 rad/s with brakes.
KP, KD = [100.0], [20.0]
RECORDED = ['joint_states', 'effort_commands', 'controller_state', '/diagnostics']
SINGLE_PUBLISHER = ['/joint_states', '/effort_commands', '/controller_state']
PROCESSES = ['simulated_plant', 'torque_controller', 'setpoint_generator', 'mcap_recorder']
PLANT, CONTROLLER = 'simulated_plant', 'torque_controller'


# --- /proc ----------------------------------------------------------------------------------------

def parse_vm_rss(status_text: str) -> int:
    """Bytes of ``VmRSS`` in the text of ``/proc/PID/status`` (0 if absent: a zombie)."""
    for line in status_text.splitlines():
        if line.startswith('VmRSS:'):
            value, unit = line.split()[1:3]
            if unit != 'kB':
                raise ValueError(f'/proc/PID/status: VmRSS in {unit!r}, expected kB')
            return int(value) * 1024
    return 0


def parse_stat(stat_text: str) -> tuple:
    """(ppid, utime + stime in clock ticks) from the text of ``/proc/PID/stat``. The command name
    (field 2) is in parentheses and may hold spaces or ')': the fields are counted after its last ')'."""
    rest = stat_text[stat_text.rindex(')') + 2:].split()
    # rest[0] is field 3 (state): ppid is field 4, utime 14, stime 15
    return int(rest[1]), int(rest[11]) + int(rest[12])


def _read(path) -> str:
    with open(path) as f:
        return f.read()


def process_tree(pid: int, proc='/proc') -> list:
    """``pid`` and every descendant of it alive now."""
    parent = {}
    for entry in os.listdir(proc):
        if entry.isdigit():
            try:
                parent[int(entry)] = parse_stat(_read(f'{proc}/{entry}/stat'))[0]
            except (OSError, ValueError, IndexError):
                continue
    tree, frontier = [pid], [pid]
    while frontier:
        kids = [p for p, pp in parent.items() if pp in frontier]
        tree += kids
        frontier = kids
    return tree


def sample_process(pid: int, proc='/proc') -> dict:
    """{'rss': bytes, 'cpu_s': CPU seconds} of ``pid`` and its descendants (None if it is gone)."""
    rss, ticks = 0, 0
    for p in process_tree(pid, proc):
        try:
            rss += parse_vm_rss(_read(f'{proc}/{p}/status'))
            ticks += parse_stat(_read(f'{proc}/{p}/stat'))[1]
        except (OSError, ValueError, IndexError):
            if p == pid:
                return None
    return {'rss': rss, 'cpu_s': ticks / os.sysconf('SC_CLK_TCK')}


def loadavg() -> list:
    return [float(x) for x in _read('/proc/loadavg').split()[:3]]


# --- figures from the samples ---------------------------------------------------------------------

def rss_growth(samples: list, name: str, after_s: float) -> float:
    """Bytes the RSS of ``name`` grew from the first sample at or after ``after_s`` to the last."""
    series = [(s['t'], s['procs'][name]['rss']) for s in samples if s['procs'].get(name)]
    base = next((r for t, r in series if t >= after_s - 1e-9), None)
    if base is None:
        last = series[-1][0] if series else None
        raise ValueError(f'no sample of {name} at or after {after_s} s (last: {last})')
    return float(series[-1][1] - base)


def cpu_shares(samples: list, name: str) -> list:
    """CPU share of ``name`` over each interval between samples (1.0 = one core busy)."""
    out = []
    for a, b in zip(samples, samples[1:]):
        pa, pb = a['procs'].get(name), b['procs'].get(name)
        ok = pa and pb and b['t'] > a['t']
        out.append((pb['cpu_s'] - pa['cpu_s']) / (b['t'] - a['t']) if ok else math.nan)
    return out


def sequence_losses(sequence: np.ndarray) -> dict:
    """What the publisher sequence numbers of one publisher's messages in a bag say: the first and
    last number recorded, the messages recorded, the numbers in between never recorded (lost)
    and numbers recorded twice."""
    seq = np.asarray(sequence, dtype=np.int64)
    if seq.size == 0:
        return {'first': None, 'last': None, 'recorded': 0, 'lost': 0, 'duplicates': 0}
    unique = np.unique(seq)
    first, last = int(unique[0]), int(unique[-1])
    return {'first': first, 'last': last, 'recorded': int(seq.size),
            'lost': int(last - first + 1 - unique.size), 'duplicates': int(seq.size - unique.size)}


# --- reading the bag ------------------------------------------------------------------------------

def _diag_values(status) -> dict:
    d = {kv.key: kv.value for kv in status.values}
    d['_level'] = int(status.level if isinstance(status.level, int) else ord(status.level))
    d['_message'] = status.message
    return d


def _num(d, key):
    try:
        return float(d[key])
    except (KeyError, TypeError, ValueError):
        return math.nan


def read_bag(path) -> dict:
    """Losses, non-finite values and the /diagnostics series (receive time ns, values) of a soak's bag."""
    from robot_dynamics.bag.reader import open_bag
    from robot_dynamics.ros.serialization import decoded
    with open_bag(path) as bag:
        present = [t for t in SINGLE_PUBLISHER if bag.topic(t) is not None]
        cols = bag.read_columns(present)
        losses = {t: sequence_losses(cols[t].sequence) for t in present}
        nonfinite = {}
        for t, fields in (('/joint_states', ['position', 'velocity', 'effort']),
                          ('/effort_commands', ['data'])):
            if t in cols and len(cols[t]):
                nonfinite[t] = int(sum(np.count_nonzero(~np.isfinite(cols[t].column(f))) for f in fields))
            else:
                nonfinite[t] = None
        diags = {PLANT: [], CONTROLLER: []}
        if bag.topic('/diagnostics') is not None:
            for m, msg in decoded(bag, ['/diagnostics']):
                for st in msg.status:
                    if is_status_of(st.name, PLANT):
                        diags[PLANT].append((m.log_time, _diag_values(st)))
                    elif is_status_of(st.name, f'/{CONTROLLER}', 'control loop'):
                        diags[CONTROLLER].append((m.log_time, _diag_values(st)))
                    elif is_status_of(st.name, f'/{CONTROLLER}', 'inputs') and diags[CONTROLLER]:
                        diags[CONTROLLER][-1][1].update({f'in.{kv.key}': kv.value for kv in st.values})
        return {'losses': losses, 'nonfinite': nonfinite, 'diagnostics': diags,
                'counts': {t: i.message_count for t, i in bag.topics.items()}, 'closed': bool(bag.closed)}


def _at(series, t_ns):
    """The last (time, values) of ``series`` received at or before ``t_ns`` (None before the first)."""
    best = None
    for lt, d in series:
        if lt <= t_ns:
            best = d
        else:
            break
    return best


def diagnostics_per_sample(samples, diags) -> list:
    """Per sample: the plant's and controller's figures of their last /diagnostics before it; the
    on-time share over the interval before it (answered cycles / cycles of that interval; for the
    first sample with diagnostics, since the loop started)."""
    rows, prev = [], (0.0, 0.0)
    for s in samples:
        p = _at(diags[PLANT], s['wall_ns']) or {}
        c = _at(diags[CONTROLLER], s['wall_ns']) or {}
        cycles, answered = _num(p, 'loop_cycles'), _num(p, 'loop_answered')
        if cycles > prev[0]:
            window = (answered - prev[1]) / (cycles - prev[0])
        else:
            window = math.nan
        prev = (cycles, answered) if not math.isnan(cycles) else prev
        rows.append({'t': s['t'], 'plant_steps': _num(p, 'steps'), 'on_time_share': window,
                     'on_time_share_total': _num(p, 'loop_answered_share'),
                     'jitter_p50_us': _num(p, 'loop_jitter_p50_us'),
                     'jitter_p99_us': _num(p, 'loop_jitter_p99_us'),
                     'jitter_max_us': _num(p, 'loop_jitter_max_us'),
                     'real_time_factor': _num(p, 'real_time_factor'),
                     'command_timeouts': _num(p, 'commands_timeouts'), 'plant_fault': p.get('fault', ''),
                     'controller_commands': _num(c, 'commands'),
                     'compute_p99_us': _num(c, 'compute_time_p99_us'),
                     'callback_p99_us': _num(c, 'callback_time_p99_us'),
                     'state_rate_hz': _num(c, 'state_rate_hz')})
    return rows


# --- the run --------------------------------------------------------------------------------------

def node_params(kp=KP, kd=KD):
    from robot_dynamics.paths import config_path
    start = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]          # the tour's start (and end)
    return {
        PLANT: {'model': MODEL, 'mode': 'realtime', 'dt': DT, 'initial_positions': start,
                'qos_depth': DEPTH, 'publish_clock': False},
        CONTROLLER: {'model': MODEL, 'control_law': 'computed_torque', 'kp': list(kp), 'kd': list(kd),
                     'publish_terms': False, 'command_qos_depth': DEPTH, 'output_qos_depth': DEPTH},
        'setpoint_generator': {'model': MODEL, 'loop': True,
                               'trajectory_file': str(config_path('trajectories', 'ur5e_tour.yaml'))},
    }


def run_soak(duration=600.0, interval=30.0, out_dir=None, keep_bag=False, log=print,
             start_timeout=90.0, kp=KP, kd=KD) -> dict:
    """Run the loop and the recorder for ``duration`` s after all four are up, sample every
    ``interval`` s, stop them, read the bag. Returns a JSON-able dict (see ``bench/bench_soak.py``).
    The processes inherit this process's environment (call :func:`robot_dynamics.testing.isolate_ros`
    first); every process started is stopped before this returns."""
    from robot_dynamics.testing import NodeProcess
    work = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix='rd_soak_'))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'soak_bag'
    if bag.exists():
        shutil.rmtree(bag)
    params = node_params(kp, kd)
    t_launch = time.monotonic()
    load_before = loadavg()
    procs = {}
    samples = []
    result = {'duration_s': duration, 'interval_s': interval, 'model': MODEL, 'dt': DT, 'qos_depth': DEPTH,
              'kp': list(kp), 'kd': list(kd),
              'load_before': load_before, 'log_dir': str(work), 'cpu_count': os.cpu_count()}
    try:
        procs['mcap_recorder'] = NodeProcess('mcap_recorder', log_dir=work,
                                             args=['-o', str(bag), *RECORDED, '--model', MODEL])
        procs[CONTROLLER] = NodeProcess(CONTROLLER, params=params[CONTROLLER], log_dir=work)
        procs['setpoint_generator'] = NodeProcess('setpoint_generator', params=params['setpoint_generator'],
                                                  log_dir=work)
        procs[PLANT] = NodeProcess(PLANT, params=params[PLANT], log_dir=work)
        rec = procs['mcap_recorder']
        wanted = [f'recording /{t.lstrip("/")} (' for t in RECORDED]
        deadline = time.monotonic() + start_timeout
        while time.monotonic() < deadline:
            dead = [n for n, p in procs.items() if p.returncode is not None]
            if dead:
                raise RuntimeError(f'{dead[0]} exited during start-up:\n{procs[dead[0]].output()[-3000:]}')
            if all(w in rec.output() for w in wanted):
                break
            time.sleep(0.05)
        else:
            raise RuntimeError(f'the recorder did not subscribe to {RECORDED} in {start_timeout} s:\n'
                               f'{rec.output()[-3000:]}')
        t0 = time.monotonic()
        result['start_up_s'] = t0 - t_launch
        n = int(math.floor(duration / interval + 1e-9))
        for k in range(n + 1):
            target = t0 + k * interval
            while time.monotonic() < target:
                time.sleep(min(0.2, max(0.0, target - time.monotonic())))
            now = time.monotonic()
            s = {'t': now - t0, 'wall_ns': time.time_ns(), 'load': loadavg(), 'procs': {},
                 'alive': {name: p.returncode is None for name, p in procs.items()}}
            for name, p in procs.items():
                s['procs'][name] = sample_process(p.proc.pid) if p.returncode is None else None
            samples.append(s)
            log(_sample_line(s))
        result['alive_at_end'] = {name: p.returncode is None for name, p in procs.items()}
    finally:
        for name in ['setpoint_generator', PLANT, CONTROLLER, 'mcap_recorder']:
            if name in procs:
                procs[name].stop(timeout=20.0)
        result['exit_codes'] = {name: p.returncode for name, p in procs.items()}
    result['load_after'] = loadavg()
    result['samples'] = samples
    result['recorder_line'] = next((ln for ln in procs['mcap_recorder'].log_path.read_text(errors='replace')
                                    .splitlines() if 'wrote ' in ln), '')
    result['plant_fault_logged'] = 'plant fault' in procs[PLANT].log_path.read_text(errors='replace')
    b = read_bag(bag)
    result['bag'] = {'path': str(bag), 'closed': b['closed'], 'counts': b['counts'], 'losses': b['losses'],
                     'nonfinite': b['nonfinite']}
    result['rows'] = diagnostics_per_sample(samples, b['diagnostics'])
    last_c = b['diagnostics'][CONTROLLER][-1][1] if b['diagnostics'][CONTROLLER] else {}
    result['controller_commands_last_diagnostics'] = _num(last_c, 'commands')
    result['plant_faults'] = sorted({d.get('fault', '') for _t, d in b['diagnostics'][PLANT]} - {''})
    result['plant_diagnostics'] = len(b['diagnostics'][PLANT])
    result['controller_diagnostics'] = len(b['diagnostics'][CONTROLLER])
    result['cpu_share'] = {name: cpu_shares(samples, name) for name in PROCESSES}
    if not keep_bag:
        shutil.rmtree(bag, ignore_errors=True)
        result['bag']['path'] = None
    return result


def _sample_line(s) -> str:
    parts = [f'{name} {v["rss"] / 2**20:.1f} MB' if v else f'{name} gone' for name, v in s['procs'].items()]
    return f't = {s["t"]:6.1f} s  load {s["load"][0]:.2f}  RSS: ' + ', '.join(parts)


# --- the report -----------------------------------------------------------------------------------

SHORT = {PLANT: 'plant', CONTROLLER: 'controller', 'setpoint_generator': 'generator',
         'mcap_recorder': 'recorder'}


def _f(x, spec='.1f'):
    return '-' if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table(result, growth_from=60.0) -> str:
    """The per-sample table (RSS MB and CPU share per process, loop figures), then the verdicts."""
    samples, rows = result['samples'], result['rows']
    head = ['t s', 'load'] + [f'{SHORT[n]} MB' for n in PROCESSES] + [f'{SHORT[n]} CPU' for n in PROCESSES] \
        + ['on-time', 'jit p99 us', 'ctl p99 us', 'steps']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    shares = result['cpu_share']
    for i, (s, r) in enumerate(zip(samples, rows)):
        cells = [_f(s['t'], '.0f'), _f(s['load'][0], '.2f')]
        cells += [_f(s['procs'][n]['rss'] / 2**20) if s['procs'].get(n) else 'gone' for n in PROCESSES]
        cells += [_f(shares[n][i - 1], '.2f') if i else '-' for n in PROCESSES]
        cells += [_f(r['on_time_share'], '.3f'), _f(r['jitter_p99_us'], '.0f'),
                  _f(r['compute_p99_us'], '.0f'), _f(r['plant_steps'], '.0f')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    v = result.get('verdict') or verdicts(result, growth_from)
    lines.append('')
    lines.append('RSS growth from t = %g s to the end: ' % growth_from
                 + ', '.join(f'{SHORT[n]} {g / 2**20:+.2f} MB' for n, g in v['rss_growth'].items()))
    lines.append('recorder (sequence numbers): ' + ', '.join(
        f'{t} {x["recorded"]} recorded, {x["lost"]} lost' for t, x in result['bag']['losses'].items()))
    commands = _f(result['controller_commands_last_diagnostics'], '.0f')
    lines.append(f'controller commands (last /diagnostics): {commands}'
                 f'; non-finite values in the bag: {result["bag"]["nonfinite"]}')
    last = rows[-1] if rows else {}
    jitter = '/'.join(_f(last.get(f'jitter_{k}_us'), '.0f') for k in ('p50', 'p99', 'max'))
    share = _f(last.get('on_time_share_total'), '.4f')
    lines.append(f'on-time share over the run: {share}; jitter p50/p99/max {jitter} us;'
                 f' command timeouts {_f(last.get("command_timeouts"), ".0f")}')
    lines.append(f'load average before {result["load_before"]}, after {result["load_after"]}')
    lines.append('verdict: ' + ('PASS' if v['ok'] else 'FAIL: ' + '; '.join(v['failures'])))
    return '\n'.join(lines)


def verdicts(result, growth_from=60.0, max_growth=5 * 2**20) -> dict:
    """The soak's pass criteria: RSS growth from ``growth_from`` s to the end at most ``max_growth``
    bytes for every process, no message lost on the recorded single-publisher topics, every process
    alive to the end, no plant fault, no non-finite value."""
    failures = []
    growth = {}
    for n in PROCESSES:
        try:
            growth[n] = rss_growth(result['samples'], n, growth_from)
        except ValueError as exc:
            failures.append(str(exc))
            continue
        if growth[n] > max_growth:
            failures.append(f'{n}: RSS grew {growth[n] / 2**20:.2f} MB after {growth_from:g} s '
                            f'(limit {max_growth / 2**20:g} MB)')
    for t, x in result['bag']['losses'].items():
        if x['lost'] or x['recorded'] == 0:
            failures.append(f'{t}: {x["lost"]} lost of {x["recorded"] + x["lost"]}')
    for t in SINGLE_PUBLISHER:
        if t not in result['bag']['losses']:
            failures.append(f'{t}: not in the bag')
    dead = [n for n, alive in result.get('alive_at_end', {}).items() if not alive]
    if dead or 'alive_at_end' not in result:
        failures.append(f'not alive at the end: {dead or "all (the run did not finish)"}')
    if result['plant_faults'] or result['plant_fault_logged']:
        failures.append(f'plant fault: {result["plant_faults"]}')
    bad = {t: c for t, c in result['bag']['nonfinite'].items() if c}
    if bad:
        failures.append(f'non-finite values: {bad}')
    return {'ok': not failures, 'failures': failures, 'rss_growth': growth}


def plot(result, path) -> Path:
    """RSS vs time per process and CPU share per interval per process, one PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    samples = result['samples']
    t = np.array([s['t'] for s in samples])
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    for n in PROCESSES:
        rss = [s['procs'][n]['rss'] / 2**20 if s['procs'].get(n) else np.nan for s in samples]
        ax1.plot(t, rss, 'o-', ms=3, label=SHORT[n])
        ax2.stairs(result['cpu_share'][n], t, label=SHORT[n])
    ax1.set_ylabel('RSS, MB')
    ax1.legend(loc='center right', fontsize=8)
    ax1.set_title(f'soak: {result["model"]}, realtime plant at {1 / result["dt"]:.0f} Hz, computed torque, '
                  f'recorder; load {result["load_before"][0]:.1f} -> {result["load_after"][0]:.1f}',
                  fontsize=9)
    ax2.set_ylabel('CPU share (1 = one core)')
    ax2.legend(loc='upper right', fontsize=8)
    ax3.plot(t, [r['on_time_share'] for r in result['rows']], 'o-', ms=3, label='on-time share (interval)')
    ax3.set_ylim(0.0, 1.05)
    ax3.set_ylabel('answered cycles / cycles')
    ax3.set_xlabel('s since all processes were up')
    load = ax3.twinx()
    load.plot(t, [s['load'][0] for s in samples], '--', color='gray', label='load average (1 min)')
    load.set_ylim(0.0, max(1.0, max(s['load'][0] for s in samples)) * 1.1)
    load.set_ylabel('load average')
    h1, l1 = ax3.get_legend_handles_labels()
    h2, l2 = load.get_legend_handles_labels()
    ax3.legend(h1 + h2, l1 + l2, loc='lower right', fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
