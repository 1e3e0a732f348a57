"""The soak harness's pure parts (robot_dynamics.apps.soak): /proc parsing, the process tree, the
figures from the samples and the verdicts. The run itself is test/integration/test_soak.py."""
import math
import os
import time

import numpy as np
import pytest

from robot_dynamics.apps import soak

# the text of /proc/PID/stat for a command named "a) b (c" (spaces and parentheses in it)
STAT = ('4242 (a) b (c) S 17 4242 4242 0 -1 4194560 1000 0 0 0 '
        '250 50 0 0 20 0 3 0 12345 300000000 30000 18446744073709551615')


def test_parse_stat_counts_fields_after_the_last_parenthesis():
    ppid, ticks = soak.parse_stat(STAT)
    assert ppid == 17
    assert ticks == 300          # utime 250 + stime 50


def test_parse_vm_rss():
    text = 'Name:\tpython\nVmPeak:\t  999 kB\nVmRSS:\t  131072 kB\nThreads:\t7\n'
    assert soak.parse_vm_rss(text) == 131072 * 1024
    assert soak.parse_vm_rss('Name:\tzombie\nState:\tZ (zombie)\n') == 0
    with pytest.raises(ValueError, match='VmRSS'):
        soak.parse_vm_rss('VmRSS:\t 5 MB\n')


def _fake_proc(root, table):
    for pid, (ppid, rss_kb, ticks) in table.items():
        d = root / str(pid)
        d.mkdir()
        (d / 'stat').write_text(f'{pid} (node x) S {ppid} 1 1 0 -1 0 0 0 0 0 {ticks} 0 0 0 20 0 1 0 1 1 1 1')
        (d / 'status').write_text(f'Name:\tnode\nVmRSS:\t{rss_kb} kB\n')
    (root / 'self').mkdir()                       # not a pid: skipped


def test_process_tree_and_sample_sum_the_descendants(tmp_path):
    _fake_proc(tmp_path, {10: (1, 100, 5), 11: (10, 20, 3), 12: (11, 7, 2), 13: (1, 999, 99)})
    assert sorted(soak.process_tree(10, str(tmp_path))) == [10, 11, 12]
    s = soak.sample_process(10, str(tmp_path))
    assert s['rss'] == (100 + 20 + 7) * 1024
    assert s['cpu_s'] == pytest.approx(10 / os.sysconf('SC_CLK_TCK'))
    assert soak.sample_process(99, str(tmp_path)) is None          # gone


def test_sample_of_this_process_sees_its_memory_and_cpu():
    before = soak.sample_process(os.getpid())
    block = np.ones(64 * 2**20 // 8)                              # 64 MB touched
    t_end = time.process_time() + 0.3
    while time.process_time() < t_end:
        pass
    after = soak.sample_process(os.getpid())
    assert after['rss'] - before['rss'] > 50 * 2**20
    assert after['cpu_s'] - before['cpu_s'] > 0.2
    del block


def test_sequence_losses():
    assert soak.sequence_losses([5, 6, 7, 8]) == {'first': 5, 'last': 8, 'recorded': 4, 'lost': 0,
                                                  'duplicates': 0}
    got = soak.sequence_losses([1, 2, 4, 7, 7])
    assert got['lost'] == 3 and got['duplicates'] == 1 and got['recorded'] == 5
    assert soak.sequence_losses([])['recorded'] == 0


def samples(rss_mb, cpu_s, dt=10.0, name='simulated_plant'):
    return [{'t': k * dt, 'procs': {name: {'rss': int(r * 2**20), 'cpu_s': c}}}
            for k, (r, c) in enumerate(zip(rss_mb, cpu_s))]


def test_rss_growth_from_the_first_sample_after_warm_up():
    s = samples([100, 140, 150, 151, 153], [0, 1, 2, 3, 4])
    assert soak.rss_growth(s, 'simulated_plant', 20.0) == pytest.approx(3 * 2**20)
    assert soak.rss_growth(s, 'simulated_plant', 15.0) == pytest.approx(3 * 2**20)   # next sample: t = 20
    with pytest.raises(ValueError, match='no sample'):
        soak.rss_growth(s, 'simulated_plant', 50.0)


def test_cpu_shares_per_interval():
    s = samples([1, 1, 1], [0.0, 2.5, 7.5])
    assert soak.cpu_shares(s, 'simulated_plant') == pytest.approx([0.25, 0.5])


def result(growth_mb=1.0, lost=0, alive=True, nonfinite=0, fault=''):
    s = []
    for k in range(4):
        s.append({'t': 20.0 * k, 'procs': {n: {'rss': int((100 + (growth_mb if k == 3 else 0)) * 2**20),
                                                'cpu_s': float(k)} for n in soak.PROCESSES}})
    losses = {t: {'first': 1, 'last': 100, 'recorded': 100 - lost, 'lost': lost, 'duplicates': 0}
              for t in soak.SINGLE_PUBLISHER}
    return {'samples': s, 'alive_at_end': dict.fromkeys(soak.PROCESSES, alive),
            'bag': {'losses': losses, 'nonfinite': {'/joint_states': nonfinite, '/effort_commands': 0}},
            'plant_faults': [fault] if fault else [], 'plant_fault_logged': False}


def test_verdicts_pass_and_each_failure():
    assert soak.verdicts(result(), growth_from=20.0)['ok']
    v = soak.verdicts(result(growth_mb=6.0), growth_from=20.0)
    assert not v['ok'] and sum('RSS grew' in f for f in v['failures']) == len(soak.PROCESSES)
    assert any('lost' in f for f in soak.verdicts(result(lost=2), 20.0)['failures'])
    assert any('not alive' in f for f in soak.verdicts(result(alive=False), 20.0)['failures'])
    assert any('non-finite' in f for f in soak.verdicts(result(nonfinite=1), 20.0)['failures'])
    assert any('plant fault' in f for f in soak.verdicts(result(fault='NaN state'), 20.0)['failures'])


def test_on_time_share_per_interval_from_the_diagnostics():
    diags = {soak.PLANT: [(100, {'loop_cycles': '1000', 'loop_answered': '900', 'steps': '1000'}),
                          (200, {'loop_cycles': '3000', 'loop_answered': '2500', 'steps': '3000'})],
             soak.CONTROLLER: []}
    at = [{'t': 0.0, 'wall_ns': 50}, {'t': 1.0, 'wall_ns': 150}, {'t': 2.0, 'wall_ns': 250}]
    rows = soak.diagnostics_per_sample(at, diags)
    assert math.isnan(rows[0]['on_time_share'])                       # no diagnostics yet
    assert rows[1]['on_time_share'] == pytest.approx(0.9)               # since the loop started
    assert rows[2]['on_time_share'] == pytest.approx(1600 / 2000)       # this interval only
    assert rows[2]['plant_steps'] == 3000.0 and math.isnan(rows[2]['compute_p99_us'])
